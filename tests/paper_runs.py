"""The paper scenario in process as the suite runs it: on a LAN and over the
impaired link with TDPA on at both ends. A module of its own so that worker processes can
import it (``conftest.paper_runs`` runs both at once)."""

from __future__ import annotations

from pathlib import Path

from common.scenario import default_scenario_path, load_scenario

IMPAIRED = "delay=50ms,jitter=10ms,loss=5%,burst=3"  # each way


def paper_run(name: str, out: Path) -> dict:
    """``results.json`` of the ``"lan"`` or ``"impaired"`` run, written to ``out``."""
    from netem.profile import parse_profile
    from student_station.config import StudentConfig
    from teacher_station.config import TeacherConfig
    from teleteach.experiment import run_one_inproc, with_tdpa

    scenario = load_scenario(default_scenario_path())
    if name == "lan":
        return run_one_inproc(scenario, TeacherConfig(), StudentConfig(), 0, out)
    if name != "impaired":
        raise ValueError(f"no paper run named {name!r}")
    teacher, student = with_tdpa(TeacherConfig(), True), with_tdpa(StudentConfig(), True)
    return run_one_inproc(scenario, teacher, student, 0, out, profile=parse_profile(IMPAIRED))
