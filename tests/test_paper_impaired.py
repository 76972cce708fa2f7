"""The paper scenario over an impaired channel, in process (issue 5, test 3): 50 ms one way with
10 ms of jitter and 5% loss in bursts of 3, in both directions, TDPA on: all five skills are
still learned. 225 s simulated, about 3 minutes."""

from __future__ import annotations

import pytest

from netem.spec import parse_profile
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.experiment import run_one_inproc, with_tdpa

pytestmark = pytest.mark.slow

SPEC = "delay=50ms,jitter=10ms,loss=5%,burst=3"


def test_all_five_skills_are_learned_over_a_bad_link_with_tdpa(tmp_path, paper):
    profile = parse_profile(SPEC)
    results = run_one_inproc(
        paper,
        with_tdpa(TeacherConfig(), True),
        with_tdpa(StudentConfig(), True),
        0,
        tmp_path,
        profile=profile,
    )
    rows = [
        f"{s['name']}: learned {s['learned']}, cycles {s['cycles_to_learn']}, "
        f"Ω {s['omega_learned']}, motion {s['motion_rmse_m']}, force {s['force_rmse_n']}"
        for s in results["skills"]
    ]
    print("\n" + "\n".join(rows))
    assert results["tdpa"] is True and results["netem"]["label"] == SPEC
    for s in results["skills"]:
        assert s["learned"], s
    net = results["network"]
    assert 0.03 < net["lost"] / net["sent"] < 0.07  # the loss was there
    assert 50.0 < net["mean_delay_ms"] < 55.0  # 50 ms, the jitter, one lockstep tick
    pas = results["passivity"]
    assert not pas["diverged"]
    assert pas["min_channel_energy_j"] >= -1e-9
