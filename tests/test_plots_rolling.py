"""``plot_rolling`` writes P2's Figs. 6-10 and the thickness summary as valid PNGs from a
synthetic rolling run directory (results.json and the student's trace, no simulation); a
figure whose phase is missing is skipped with a warning naming the phase."""

from __future__ import annotations

import json
import warnings

import matplotlib.image as mpimg
import numpy as np
import pytest

from teleteach.plots_rolling import (
    FIGURES,
    MissingPhaseWarning,
    fig8_soft,
    load_run,
    plot_rolling,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PHASES = (
    "demo-motion", "demo-force", "reproduce-medium", "fail-soft", "fail-stiff", "correct-soft",
    "replay-soft",
)  # fmt: skip
# the student's trace columns and widths (student_station/rolling/station.py::TRACE)
COLUMNS = {
    "t": 1, "t_clock": 1, "phase": 1, "stage": 1, "stroke": 1, "sphase": 1, "beta": 1,
    "f_kf": 3, "f_raw": 3, "f_true": 3, "x": 3, "x_d": 3, "f_d": 1, "u": 3, "gamma": 1, "u_dev": 3,
    "delta_n": 1, "h_n": 1, "thickness": 1, "sinkage": 1,
}  # fmt: skip
DT_S = 0.01
# one phase's rows: hover, approach, three strokes of ROLL, retreat
STAGES = [0] * 10 + [1] * 10 + [3] * 30 + [5] * 10
STROKES = [-1] * 20 + [0] * 10 + [1] * 10 + [2] * 10 + [-1] * 10


def phase_figures(name: str, t0_s: float) -> dict:
    stuck = name in ("fail-soft", "correct-soft")
    return {
        "name": name,
        "dough": {"name": "soft-a" if stuck else "medium", "yield_pa": 450.0 if stuck else 1200.0},
        "control": "autonomous",
        "fy_max_n": 7.0 if stuck else 1.5,
        "fz_mean_n": -5.0,
        "stuck": stuck,
        "t_stuck_s": t0_s + 0.32 if stuck else None,
        "success": not stuck,
        "thickness_start_m": 0.020,
        "thickness_end_m": 0.015,
        "thinning": 0.25,
        "fy_max_per_stroke_n": [7.0, 0.6, 0.9] if stuck else [1.4, 1.3, 1.5],
    }


def trace_rows(n_phases: int) -> dict[str, np.ndarray]:
    n = n_phases * len(STAGES)
    rng = np.random.default_rng(0)
    trace = {k: np.zeros((n, w)).squeeze(axis=1) if w == 1 else np.zeros((n, w))
             for k, w in COLUMNS.items()}  # fmt: skip
    trace["t"] = trace["t_clock"] = DT_S * np.arange(n)
    trace["phase"] = np.repeat(np.arange(n_phases), len(STAGES)).astype(float)
    trace["stage"] = np.tile(STAGES, n_phases).astype(float)
    trace["stroke"] = np.tile(STROKES, n_phases).astype(float)
    s = np.linspace(0.0, 3.0 * np.pi, n)
    trace["x"][:] = np.column_stack([0.5 + 1e-4 * np.sin(s), 0.06 * np.cos(s), 0.25 + 0 * s])
    trace["x_d"] = trace["x"].copy()
    trace["f_kf"][:] = np.column_stack([0.1 * rng.standard_normal(n), 1.5 * np.sin(s), -5 + 0 * s])
    trace["f_d"][:] = -5.0
    trace["gamma"] = (trace["stage"] == 3).astype(float)
    trace["delta_n"] = np.clip(np.sin(s), 0.0, None)
    trace["h_n"] = np.linspace(0.0, 3.0, n)
    return trace


def write_run(path, names=PHASES, trace_phases: int | None = None):
    path.mkdir(parents=True, exist_ok=True)
    phase_s = len(STAGES) * DT_S
    phases = [phase_figures(name, i * phase_s) for i, name in enumerate(names)]
    results = {"scenario": "dough", "rolling": {"phases": phases}}
    (path / "results.json").write_text(json.dumps(results))
    trace = trace_rows(len(names) if trace_phases is None else trace_phases)
    np.savez_compressed(path / "student_trace.npz", **trace)
    np.savez_compressed(path / "teacher_trace.npz", t=trace["t"], phase=trace["phase"])
    return path


def assert_png(path, min_width: int):
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert path.stat().st_size > 20_000  # a drawn figure, not an empty canvas
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[1] >= min_width and image.shape[0] > 600
    assert image[..., :3].std() > 0.05  # not a blank image


def test_writes_the_six_figures(tmp_path):
    run = write_run(tmp_path / "seed0")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MissingPhaseWarning)
        written = plot_rolling(run, tmp_path / "plots")
    assert [p.name for p in written] == list(FIGURES)
    assert len(written) == 6
    for path in written:
        assert path.parent == tmp_path / "plots"
        wide = path.name in ("p2_fig7_force.png", "p2_thickness.png")
        assert_png(path, 1800 if wide else 1000)


def test_missing_phase_is_skipped_with_a_warning_naming_it(tmp_path):
    run = write_run(tmp_path / "seed0", names=("fail-stiff",))
    with pytest.warns(MissingPhaseWarning) as caught:
        written = plot_rolling(run, tmp_path)
    assert [p.name for p in written] == ["p2_thickness.png"]  # fail-stiff's phase is there
    messages = "\n".join(str(w.message) for w in caught)
    for name in ("demo-motion", "demo-force", "fail-soft", "correct-soft", "replay-soft"):
        assert f"phase {name!r} not in the run (the run's phases: fail-stiff)" in messages
    assert "p2_fig8_soft.png not written" in messages
    assert not (tmp_path / "p2_fig8_soft.png").exists()


def test_phase_without_trace_rows_is_skipped(tmp_path):
    run = load_run(write_run(tmp_path, names=PHASES, trace_phases=3))  # rows of phases 0-2 only
    with pytest.warns(MissingPhaseWarning, match="'fail-soft' has no rows in the student's trace"):
        assert fig8_soft(run, tmp_path / "p2_fig8_soft.png") is None
    assert not (tmp_path / "p2_fig8_soft.png").exists()


def test_phase_rows_and_times(tmp_path):
    run = load_run(write_run(tmp_path))
    ph = run.phase("fail-soft", "test")
    assert ph.t[0] == 0.0 and len(ph.t) == len(STAGES)
    assert np.all(ph.rows["phase"] == PHASES.index("fail-soft"))
    assert ph.roll_spans() == [pytest.approx((0.20, 0.49))]  # rows 20-49 of the phase
    assert ph.stroke_starts() == pytest.approx([0.30, 0.40])
    assert ph.since_start(ph.figures["t_stuck_s"]) == pytest.approx(0.32)


def test_not_a_rolling_run(tmp_path):
    write_run(tmp_path)
    (tmp_path / "results.json").write_text(json.dumps({"scenario": "paper", "runs": []}))
    with pytest.raises(ValueError, match="no 'rolling' section"):
        load_run(tmp_path)
