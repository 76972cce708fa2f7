"""``plot_sweep`` writes valid PNGs of a sweep, from in-memory rows or rows read back from CSV,
and nothing when the sweep has a single delay and a single loss."""

from __future__ import annotations

import csv
import io
import itertools

import matplotlib.image as mpimg
import pytest

from teleteach.plots import normalise, plot_sweep

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic_rows(delays=(0.0, 50.0, 150.0), losses=(0.0, 0.05), seeds=2) -> list[dict]:
    rows = []
    for delay, loss, tdpa, seed in itertools.product(delays, losses, (True, False), range(seeds)):
        diverged = not tdpa and delay == max(delays) and loss == 0.0 and seed == 1
        learned = 0 if diverged else (2 if tdpa or delay < 100 else 1)
        rows.append(
            {
                "profile": "none"
                if delay == 0 and loss == 0
                else f"delay={delay:g}ms,loss={loss:.0%}",
                "delay_ms": delay,
                "loss": loss,
                "tdpa": tdpa,
                "seed": seed,
                "skills_learned": learned,
                "skills": 2,
                "mean_cycles": None if learned == 0 else 6.0 + delay / 50 + 10 * loss + seed,
                "mean_motion_rmse_m": None if diverged else 0.002 + delay * 1e-5 + 0.001 * seed,
                "mean_force_rmse_n": None
                if (diverged or seed == 1 and loss)
                else 0.5 + delay / 100,
                "min_channel_energy_j": -250.0 if diverged else (0.0 if tdpa else -0.01 * delay),
                "diverged": diverged,
            }
        )
    return rows


def csv_round_trip(rows: list[dict]) -> list[dict]:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    buf.seek(0)
    return list(csv.DictReader(buf))


def assert_png(path):
    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[1] > 500 and image.shape[0] > 300


@pytest.mark.parametrize("as_csv", [False, True], ids=["memory", "csv"])
def test_plot_sweep_writes_delay_and_loss_pngs(tmp_path, as_csv):
    rows = synthetic_rows()
    if as_csv:
        rows = csv_round_trip(rows)
        assert rows[0]["tdpa"] == "True" and any(r["mean_cycles"] == "" for r in rows)
    out = tmp_path / "plots"
    written = plot_sweep(rows, out)
    assert written == [out / "sweep_delay.png", out / "sweep_loss.png"]
    for path in written:
        assert_png(path)


def test_single_delay_and_loss_writes_nothing(tmp_path):
    rows = synthetic_rows(delays=(50.0,), losses=(0.0,))
    assert plot_sweep(rows, tmp_path / "a") == []
    assert plot_sweep(csv_round_trip(rows), tmp_path / "b") == []
    assert plot_sweep([], tmp_path / "c") == []
    assert not any(tmp_path.iterdir())


def test_delay_only_sweep_writes_only_delay_png(tmp_path):
    written = plot_sweep(synthetic_rows(losses=(0.0,)), tmp_path)
    assert written == [tmp_path / "sweep_delay.png"]
    assert_png(written[0])


def test_normalise():
    assert normalise("") is None and normalise("None") is None and normalise(None) is None
    assert normalise("True") is True and normalise("False") is False and normalise(True) is True
    assert normalise("0.05") == 0.05 and normalise("3") == 3.0 and normalise(2) == 2.0
    assert normalise("none") == "none"  # a profile label, not a missing value
    assert normalise(float("nan")) is None
