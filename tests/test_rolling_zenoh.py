"""The rolling stations as two real processes over Zenoh on loopback: the dough scenario's
demonstration (motion, then force) and its reproduction, as ``teleteach demo`` runs them, and
the same scenario in process: the same verdicts, figures close (≈ 30 s in real time)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from common.rolling_scenario import load_rolling_scenario
from student_station.rolling.config import RollingStudentConfig
from teacher_station.config import TeacherConfig
from teleteach.rolling_run import rolling_results, run_rolling_inproc

pytestmark = [pytest.mark.integration, pytest.mark.slow]

DOUGH = Path(__file__).resolve().parent.parent / "scenarios" / "dough.toml"


def demonstration_only(tmp_path: Path) -> Path:
    """dough.toml cut after its reproduction phase."""
    text = DOUGH.read_text()
    cut = text.index('[[phase]]\nname = "fail-soft"')
    path = tmp_path / "dough-demo.toml"
    path.write_text(text[:cut])
    return path


def test_the_demonstration_over_zenoh_matches_the_one_in_process(tmp_path):
    scn_path = demonstration_only(tmp_path)
    out = tmp_path / "zenoh"
    proc = subprocess.run(
        [sys.executable, "-m", "teleteach", "demo", "--scenario", str(scn_path), "--out", str(out)],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-2000:]
    zenoh = json.loads((out / "results.json").read_text())
    assert zenoh["transport"] == "zenoh"
    scn = load_rolling_scenario(scn_path)
    teacher, student, info = run_rolling_inproc(scn, TeacherConfig(), RollingStudentConfig())
    inproc = rolling_results(scn, teacher.report(), student.report(), student.trace.arrays())
    z = {p["name"]: p for p in zenoh["rolling"]["phases"]}
    i = {p["name"]: p for p in inproc["rolling"]["phases"]}
    assert list(z) == list(i) == ["demo-motion", "demo-force", "reproduce-medium"]
    for name in z:
        assert z[name]["expect"]["passed"] and i[name]["expect"]["passed"], name
        for key in ("success", "stuck", "finished"):
            assert z[name][key] == i[name][key], (name, key)
        assert abs(z[name]["fy_max_n"] - i[name]["fy_max_n"]) < 0.3, name  # 0.0-0.15 N
        assert abs(z[name]["fz_mean_n"] - i[name]["fz_mean_n"]) < 0.3, name
    # the student process saved the demonstrated skill; both stations kept real time
    assert [Path(p).name.split("-t")[0] for p in zenoh["rolling"]["library"]] == ["demo"]
    for role in ("teacher", "student"):
        assert zenoh["loop"][role]["on_time_fraction"] > 0.97, role
    assert zenoh["network"]["student"]["rejected"] == 0
    assert "reproduce-medium" in proc.stdout  # the summary table
