"""P2's dough experiment end to end in process (``scenarios/dough.toml``): both rolling
stations in lockstep, every phase run as the teacher announces it, the demonstrations learned,
the correction learned by H, the skills saved and reloaded.

One run (≈ 77 s simulated, ≈ 30 s wall) shared by the tests. Bounds are the measured figures
with a margin a 1.5× regression crosses, or P2's threshold where it is tighter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.rolling_scenario import load_rolling_scenario
from student_station.rolling.config import RollingStudentConfig
from student_station.rolling.skill_file import load_compliant
from teacher_station.config import TeacherConfig
from teleteach.rolling_eval import play
from teleteach.rolling_run import rolling_results, run_rolling_inproc

pytestmark = pytest.mark.slow

DOUGH = Path(__file__).resolve().parent.parent / "scenarios" / "dough.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    scn = load_rolling_scenario(DOUGH)
    skills = tmp_path_factory.mktemp("skills")
    cfg = RollingStudentConfig(skills_dir=str(skills))
    teacher, student, info = run_rolling_inproc(scn, TeacherConfig(), cfg)
    results = rolling_results(
        scn, teacher.report(), student.report(), student.trace.arrays(), **info
    )
    phases = {p["name"]: p for p in results["rolling"]["phases"]}
    return {"scn": scn, "results": results, "phases": phases, "student": student}


def test_every_phase_runs_to_its_end_in_order(run):
    scn, phases = run["scn"], run["phases"]
    assert list(phases) == [p.name for p in scn.phases]
    assert run["results"]["sim_s"] < 100.0  # 77 s: the scenario ends by itself
    for spec in scn.phases:
        want = spec.strokes if spec.name not in ("fail-soft", "demo-motion") else 1
        assert phases[spec.name]["strokes_done"] >= want, spec.name


def test_the_demonstrated_skill_rolls_medium_and_fails_on_soft_and_stiff(run):
    p = run["phases"]
    medium = p["reproduce-medium"]
    assert medium["success"] and medium["fy_max_n"] < 2.0  # P2 Fig. 7 (1.51 N)
    assert -5.3 < medium["fz_mean_n"] < -4.6  # the demonstrated 5 N (−4.91 N)
    soft = p["fail-soft"]
    assert soft["stuck"] and soft["fy_max_n"] > 6.0  # P2 Fig. 8 (6.97 N)
    assert soft["strokes_done"] == 1  # given up in its first stroke
    stiff = p["fail-stiff"]
    assert not stiff["finished"] and stiff["thinning"] < 0.01 and not stiff["stuck"]  # 0.0%
    for name in ("reproduce-medium", "fail-soft", "fail-stiff"):
        assert p[name]["expect"]["passed"], name


def test_the_operator_corrects_the_force_and_h_takes_the_correction_over(run):
    c = run["phases"]["correct-soft"]
    later = c["fy_max_per_stroke_n"][2:]  # strokes 3-4: 0.98, 1.18 N (P2 Fig. 9: < 1 N)
    assert max(later) < 1.5
    assert -3.0 <= c["fz_mean_n"] <= -1.5  # the press lowered from 5 N to about 2 N (−1.90)
    corr = c["correction"]
    assert corr["gamma_fraction"] > 0.8  # the button held through the roll (0.93)
    effort = corr["effort_n_per_stroke"]  # 1.72, 2.40, 0.97, 0.48 N
    assert effort[-1] < 0.45 * effort[1]  # H took the correction over (0.20)


def test_the_corrected_skill_succeeds_on_a_new_soft_dough(run):
    r = run["phases"]["replay-soft"]
    assert r["success"] and not r["stuck"] and r["fy_max_n"] < 1.1  # P2 Fig. 10: < 2 N (0.74)
    assert -2.4 < r["fz_mean_n"] < -1.1  # the corrected press (−1.59 N)
    assert r["motion_rmse_y_m"] < 0.005  # the demonstrated stroke (1 mm)
    assert r["expect"]["passed"]


def test_the_corrected_skill_reloads_and_plays_the_same(run):
    library = run["results"]["rolling"]["library"]
    assert [Path(p).name.split("-t")[0] for p in library] == ["demo", "soft"]
    soft_path = next(p for p in library if Path(p).name.startswith("soft"))
    skill, _ = load_compliant(soft_path)
    kept = run["student"].skills["soft"]
    assert np.array_equal(skill.weights, kept.weights) and skill.h_baked
    assert skill.correction == kept.correction  # the LWPR state, float for float
    scn = run["scn"]
    _, fig = play(scn, skill, scn.doughs["soft-b"])  # the skill alone, a fresh process's way
    replay = run["phases"]["replay-soft"]
    assert fig["success"]
    assert abs(fig["fy_max_n"] - replay["fy_max_n"]) < 0.3
    assert abs(fig["fz_mean_n"] - replay["fz_mean_n"]) < 0.2


def test_the_kalman_filter_quarters_the_sensor_noise(run):
    k = run["results"]["rolling"]["kalman"]
    assert 0.35 < k["noise_raw_n"] < 0.45  # the sensor's 0.4 N
    assert k["reduction"] > 3.0  # 3.76×


def test_no_reflex_fires_and_nothing_is_rejected(run):
    safety = run["results"]["safety"]
    for role in ("student", "teacher"):
        crossed = {k: v["count"] for k, v in safety[role].items() if k != "torque" and v["count"]}
        assert not crossed, (role, crossed)
    assert run["results"]["network"]["student"]["rejected"] == 0
    assert run["results"]["refused"] is None


@pytest.mark.parametrize(
    ("skill", "yield_pa", "verdict"),
    [("soft", 360.0, "success"), ("soft", 400.0, "success"), ("demo", 400.0, "stuck"),
     ("demo", 1080.0, "success"), ("demo", 1440.0, "success"), ("soft", 1200.0, "not finished")],
)  # fmt: skip
def test_each_skill_succeeds_on_doughs_it_never_saw_around_its_own(run, skill, yield_pa, verdict):
    """The corrected skill on soft doughs ±10-20% around the one it was corrected on, the
    demonstrated one around medium; each fails where the other succeeds (roll-eval's way)."""
    from teleteach.rolling_eval import dough_with_yield

    scn = run["scn"]
    _, fig = play(
        scn, run["student"].skills[skill], dough_with_yield(scn.doughs["medium"], yield_pa)
    )
    got = "stuck" if fig["stuck"] else "success" if fig["success"] else "not finished"
    if not fig["stuck"] and fig["finished"] and not fig["success"]:
        got = "f_y too high"
    assert got == verdict, fig
