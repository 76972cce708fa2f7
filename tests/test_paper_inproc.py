"""The paper's skills end to end, in process: the student learns
each from the demonstration, takes over, reproduces it hands-off, gives the lead back when the
operator starts the next one, and saves each learned skill; a saved skill is reproduced by a
student started from it. The whole reference scenario: 225 s simulated, about 2.5 min."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from common.scenario import parse_scenario
from common.skill_metrics import skill_metrics
from student_station.config import StudentConfig
from student_station.skill_file import load_skill
from teacher_station.config import TeacherConfig
from teacher_station.operator import OperatorConfig
from teleteach.runtime import run_inproc

pytestmark = pytest.mark.slow

P1_CYCLES = {"S1": 6, "S2": 6, "S3": 3, "S4": 6, "S5": 6}  # P1 §4.2, Fig. 4

# The deterministic run's own figures (seed 0, `teleteach experiment --transport inproc`):
# cycles to learn, |Ω/ω − 1| (%), hands-off motion (mm) and force (N) RMSE. Each is held to 1.5×
# its value (Ω: 1.5× or 0.2 points, whichever is larger), so that a 2× regression fails.
MEASURED = {
    "S1": (4.96, 0.128, 3.21, 0.976),
    "S2": (4.71, 0.017, 1.03, 0.895),
    "S3": (7.11, 0.028, 3.99, 0.477),
    "S4": (3.60, 0.009, 2.42, 0.666),
    "S5": (4.11, 0.425, 3.56, 0.495),
}


@pytest.fixture(scope="module")
def paper_run(paper_runs):
    return paper_runs("lan")  # run_one_inproc(paper, TeacherConfig(), StudentConfig(), 0, out)


def test_results_json_has_every_spec_field(paper_run):
    out, results = paper_run
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["skills"] == results["skills"]
    for key in ("scenario", "transport", "seed", "netem", "tdpa", "skills", "passivity"):
        assert key in on_disk
    for key in ("network", "loop", "wall_s", "sim_s"):
        assert key in on_disk
    for skill in on_disk["skills"]:
        for key in (
            "name", "learned", "t_start", "t_autonomous", "cycles_to_learn", "omega_true",
            "omega_learned", "motion_rmse_m", "force_rmse_n",
        ):  # fmt: skip
            assert key in skill
    assert on_disk["sim_s"] == pytest.approx(225.0, abs=0.01)
    assert not on_disk["passivity"]["diverged"]


def test_all_five_skills_are_learned_within_eight_cycles(paper_run):
    _, results = paper_run
    rows = []
    for s in results["skills"]:
        rows.append(
            f"{s['name']}: cycles {s['cycles_to_learn']:.1f} (P1 ≈ {P1_CYCLES[s['name']]}), "
            f"Ω {s['omega_learned']:.3f}/{s['omega_true']}, motion {1e3 * s['motion_rmse_m']:.1f}"
            f" mm, force {s['force_rmse_n']:.2f} N"
        )
    print("\n" + "\n".join(rows))
    for s in results["skills"]:
        assert s["learned"], s
        assert s["cycles_to_learn"] <= 8.0, s
        assert abs(s["omega_learned"] / s["omega_true"] - 1.0) <= 0.03, s  # S3 included


def test_no_figure_of_the_deterministic_run_regresses(paper_run):
    _, results = paper_run
    for s in results["skills"]:
        cycles, omega_pct, motion_mm, force_n = MEASURED[s["name"]]
        assert s["cycles_to_learn"] <= 1.5 * cycles, s
        assert 100 * abs(s["omega_learned"] / s["omega_true"] - 1) <= max(1.5 * omega_pct, 0.2), s
        assert 1e3 * s["motion_rmse_m"] <= 1.5 * motion_mm, s
        assert s["force_rmse_n"] <= 1.5 * force_n, s
    assert 1e3 * results["teleop"]["xy_rmse_m"] <= 1.5 * 4.16  # teleoperation tracking
    assert results["teleop"]["force_rmse_n"] <= 1.5 * 5.48
    for role in ("teacher", "student"):  # no safety limit is ever crossed on the paper's skills
        assert not any(v["count"] for k, v in results["safety"][role].items() if k != "releases")


def test_eta_drops_below_0_1_at_each_skill_change(paper_run):
    _, results = paper_run
    for s in results["skills"][1:]:  # the first starts from η = 0
        assert s["eta_min_demo"] < 0.1, s


def test_hands_off_the_robot_keeps_reproducing_the_skill(paper_run):
    _, results = paper_run
    for s in results["skills"]:
        assert s["motion_rmse_m"] <= 0.01, s
        assert s["force_rmse_n"] <= 2.0, s
        assert s["eta_min_hands_off"] >= 0.9, s


def test_each_learned_skill_is_saved_to_the_library(paper_run):
    out, results = paper_run
    files = sorted((out / "skills").glob("*.msgpack"))
    names = {f.name.split("-t")[0] for f in files}
    assert names == {"S1", "S2", "S3", "S4", "S5"}
    for f in files:
        skill, meta = load_skill(f)
        true = next(s for s in results["skills"] if s["name"] == meta["name"])["omega_true"]
        assert abs(skill.omega / true - 1.0) < 0.03


def idle_operator_scenario(paper, seconds):
    """S1 with a 1 ms demo: the operator lets go at once (hands-off from the start)."""
    s1 = paper.skills[0]
    return s1, parse_scenario(
        {
            "name": "idle",
            "center": list(paper.center),
            "skill": [
                {
                    "name": "S1",
                    "omega": s1.omega,
                    "demo": 1e-3,
                    "hands_off": seconds,
                    "x": {"cos": list(s1.x.cos), "sin": list(s1.x.sin)},
                    "y": {"cos": list(s1.y.cos), "sin": list(s1.y.sin)},
                    "fz": {"mean": s1.fz.mean, "cos": list(s1.fz.cos)},
                }
            ],
        },
        "test",
    )


def test_a_student_started_from_a_saved_skill_reproduces_it_hands_off(paper_run, paper):
    out, _ = paper_run
    path = next((out / "skills").glob("S1-*.msgpack"))
    skill, _ = load_skill(path)
    seconds = 12.0
    s1, scenario = idle_operator_scenario(paper, seconds)
    teacher = TeacherConfig(operator=OperatorConfig(approach_s=0.0))
    run = run_inproc(scenario, teacher, StudentConfig(), seconds, skill=skill)
    tr = run.student.trace.arrays()
    t = tr["t_clock"] - run.teacher.scenario_t0_clock
    late = t > 2.0  # from the hold (2 cm above the table) onto the skill's limit cycle
    assert tr["eta"][late].min() >= 0.9
    # judged like a hands-off window of S1: map the run onto S1's hands-off time
    paper_s1 = dataclasses.replace(paper, skills=paper.skills[:1])
    shift = s1.t_hands_off - 2.0
    m = skill_metrics(
        paper_s1,
        t[late] + shift,
        tr["eta"][late],
        tr["omega"][late],
        tr["x"][late, :2],
        tr["f_ext"][late, 2],
    )[0]
    assert m["motion_rmse_m"] <= 0.01, m
    assert m["force_rmse_n"] <= 2.0, m
    assert abs(m["omega_learned"] / s1.omega - 1.0) < 0.03
    assert math.isclose(tr["omega"][late][-1], skill.omega)
