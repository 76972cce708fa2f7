"""``teleteach learn`` end to end on CSV recordings the test writes, and its errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from student_station.skill_file import load_skill
from teleteach.cli import app
from tests.synthetic import demonstration

runner = CliRunner()


def write_csv(path, t, x, f, header="t,x,y,z,fx,fy,fz"):
    rows = np.column_stack((t, x, f))
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.9g")
    return path


def test_learn_end_to_end_on_a_recording_at_another_rate(tmp_path):
    omega = 2.2
    t, x, f = demonstration(
        "circle", omega, 9 * 2 * math.pi / omega, np.random.default_rng(5), dt=1 / 250.0
    )  # recorded at 250 Hz, learned at 1 kHz
    csv = write_csv(tmp_path / "demo.csv", t, x, f)
    out, report = tmp_path / "skill.msgpack", tmp_path / "report.json"
    result = runner.invoke(app, ["learn", str(csv), "--out", str(out), "--report", str(report)])
    assert result.exit_code == 0, result.output
    rep = json.loads(report.read_text())
    assert rep["omega_learned"] == pytest.approx(omega, rel=0.01)
    assert rep["t_converged_s"] < 5 * 2 * math.pi / omega
    # measured against the noisy recording: at the noise floor (0.5 mm, 0.4 N per axis) means the
    # learned reference is as close as the recording itself lets one tell
    assert rep["motion_rmse_m"] < 1.2 * math.sqrt(3) * 0.0005
    assert rep["force_rmse_n"] < 1.2 * math.sqrt(3) * 0.4
    assert rep["samples"] == len(t)
    skill, meta = load_skill(out)
    assert skill.omega == pytest.approx(omega, rel=0.01)
    assert "learned" in result.output and "rad/s" in result.output


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda p, t, x, f: write_csv(p, t, x, f, header="t,x,y,fx,fy,fz,q"),
            "missing column(s) z",
        ),
        (lambda p, t, x, f: write_csv(p, t[::-1], x, f), "not strictly increasing"),
        (
            lambda p, t, x, f: write_csv(
                p, t, np.where(np.arange(len(t))[:, None] == 7, np.nan, x), f
            ),
            "row 9, column x",
        ),
        (lambda p, t, x, f: write_csv(p, t[:2000], x[:2000], f[:2000]), "periods"),
        (lambda p, t, x, f: p.write_text("t,x,y,z,fx,fy,fz\n0,1,2,3,four,5,6\n"), "not a number"),
    ],
    ids=["missing-column", "time-backwards", "nan", "too-short", "text"],
)
def test_bad_recordings_get_a_clear_error(tmp_path, mutate, message):
    t, x, f = demonstration("circle", 2.4, 6.0, np.random.default_rng(0))
    path = tmp_path / "bad.csv"
    mutate(path, t, x, f)
    result = runner.invoke(app, ["learn", str(path), "--out", str(tmp_path / "s.msgpack")])
    assert result.exit_code == 2
    assert "bad.csv" in result.output and message in result.output


def test_an_error_message_is_never_wrapped_whatever_the_path_length(tmp_path):
    deep = tmp_path / ("a-rather-long-folder-name-" * 6)
    deep.mkdir()
    path = deep / "bad.csv"
    path.write_text("t,x,y,z,fx,fy,fz\n0,1,2,3,four,5,6\n")
    result = runner.invoke(app, ["learn", str(path), "--out", str(tmp_path / "s.msgpack")])
    assert result.exit_code == 2
    line = next(ln for ln in result.output.splitlines() if "error:" in ln)
    assert str(path) in line and "not a number" in line
