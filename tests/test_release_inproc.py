"""An operator who lets go before the student has taken over (η ≈ 0): the released handle and
the student following it come to rest where they were, and the next skill is taught and learned
as if nothing had happened. In process, about 25 s."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.scenario import parse_scenario
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.experiment import run_one_inproc

pytestmark = pytest.mark.slow

RELEASE_S = 5.0  # far shorter than learning needs (S1 takes 4.9 cycles, 13 s)
HANDS_OFF_S = 6.0


def early_release(paper):
    circle = {"x": {"cos": [0.08]}, "y": {"sin": [-0.08]}, "fz": {"mean": -12.0, "cos": [6.0]}}
    return parse_scenario(
        {
            "name": "early-release",
            "center": list(paper.center),
            "skill": [
                {"name": "A", "omega": 2.4, "demo": RELEASE_S, "hands_off": HANDS_OFF_S, **circle},
                {
                    "name": "B",
                    "omega": 1.5,
                    "demo": 30.0,
                    "hands_off": 5.0,
                    "x": {"sin": [0.0, 0.04]},
                    "y": {"sin": [0.09]},
                    "fz": {"mean": -8.0},
                },
            ],
        },  # fmt: skip
        "test",
    )


@pytest.fixture(scope="module")
def released(paper, tmp_path_factory):
    out = tmp_path_factory.mktemp("release")
    results = run_one_inproc(early_release(paper), TeacherConfig(), StudentConfig(), 0, out)
    return out, results


def test_both_arms_stay_where_the_operator_let_go(released):
    out, results = released
    # the scenario's start: the teacher starts it when the student appears (in lockstep both
    # stations' clocks are one)
    t0 = json.loads((out / "teacher.json").read_text())["scenario_t0_s"]
    for role in ("teacher", "student"):
        trace = np.load(out / f"{role}_trace.npz")
        window = (trace["t"] >= t0 + RELEASE_S) & (trace["t"] <= t0 + RELEASE_S + HANDS_OFF_S)
        x = trace["x"][window]
        moved = np.linalg.norm(x - x[0], axis=1).max()
        assert moved < 0.05, (role, moved)
        assert np.linalg.norm(np.diff(x[-100:], axis=0), axis=1).max() < 1e-4  # at rest
    assert not results["passivity"]["diverged"]


def test_the_next_skill_is_learned_after_an_early_release(released):
    _, results = released
    a, b = results["skills"]
    assert not a["learned"]  # let go after 5 s: nothing to take over
    assert b["learned"], b
    assert abs(b["omega_learned"] / b["omega_true"] - 1.0) < 0.02, b


def test_no_safety_limit_is_crossed_by_a_release(released):
    _, results = released
    for role in ("teacher", "student"):
        crossings = {k: v["count"] for k, v in results["safety"][role].items() if k != "releases"}
        assert not any(crossings.values()), (role, crossings)
    assert results["safety"]["teacher"]["releases"] >= 1
