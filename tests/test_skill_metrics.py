"""Per-skill learning metrics on synthetic series with known answers: the results' shape, the
errors after the best shift, autonomy (the rest: ``test_skill_metrics_runs.py``)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

from common.scenario import Scenario, parse_scenario
from common.skill_metrics import SkillCriteria, skill_metrics

DT = 0.01  # s, the decimated trace's 100 Hz

SPEC_KEYS = {
    "name",
    "learned",
    "t_start",
    "t_autonomous",
    "cycles_to_learn",
    "omega_true",
    "omega_learned",
    "motion_rmse_m",
    "force_rmse_n",
}
EXTRA_KEYS = {
    "motion_shift_s",
    "force_shift_s",
    "eta_min_demo",
    "eta_min_hands_off",
    "omega_error",
    "hands_off_samples",
}

# A: circle of radius 5 cm at 2 rad/s, 0-6 s demo, 6-10 s hands-off.
# B: figure-eight at 3 rad/s, 10-15 s demo, 15-18 s hands-off.
TINY = {
    "name": "tiny",
    "center": [0.45, 0.02],
    "skill": [
        {
            "name": "A",
            "omega": 2.0,
            "demo": 6.0,
            "hands_off": 4.0,
            "x": {"cos": [0.05]},
            "y": {"sin": [0.05]},
            "fz": {"mean": -10.0, "cos": [3.0]},
        },
        {
            "name": "B",
            "omega": 3.0,
            "demo": 5.0,
            "hands_off": 3.0,
            "x": {"sin": [0.0, 0.03]},
            "y": {"sin": [0.06]},
            "fz": {"mean": -6.0, "cos": [2.0], "sin": [0.0, 1.0]},
        },
    ],
}


def tiny_scenario() -> Scenario:
    return parse_scenario(TINY, "<tiny>")


@pytest.fixture(scope="module")
def tiny() -> Scenario:
    return tiny_scenario()


@dataclass
class Run:
    """The columns skill_metrics reads; mutable so a test can spoil one thing."""

    t: np.ndarray
    eta: np.ndarray
    omega: np.ndarray
    xy: np.ndarray
    fz: np.ndarray

    def metrics(self, scenario: Scenario, **kw) -> list[dict]:
        return skill_metrics(scenario, self.t, self.eta, self.omega, self.xy, self.fz, **kw)

    def cut(self, keep: np.ndarray) -> Run:
        return Run(self.t[keep], self.eta[keep], self.omega[keep], self.xy[keep], self.fz[keep])


def perfect(
    scenario: Scenario,
    motion_lag_s: float = 0.0,
    force_lag_s: float = 0.0,
    learn_s: float = 3.0,
    radius_gain: float = 1.0,
    t: np.ndarray | None = None,
) -> Run:
    """The student reproducing each skill exactly, ``motion_lag_s`` / ``force_lag_s`` late, with η
    0 at each skill's start and 1 from ``t_start + learn_s`` on (a step), Ω = ω throughout. The
    x-y offsets from the centre are scaled by ``radius_gain``. Starts half a second before 0."""
    if t is None:
        t = np.round(np.arange(-50, round(scenario.duration_s / DT)) * DT, 9)
    eta = np.zeros_like(t)
    omega = np.full_like(t, np.nan)
    xy = np.full((t.size, 2), np.nan)
    fz = np.full_like(t, np.nan)
    center = np.array(scenario.center)
    for s in scenario.skills:
        w = (t >= s.t_start) & (t < s.t_end)
        eta[w] = np.where(t[w] >= s.t_start + learn_s, 1.0, 0.0)
        omega[w] = s.omega
        xy[w] = center + radius_gain * s.position(s.phase(t[w] - motion_lag_s)).T
        fz[w] = s.fz.value(s.phase(t[w] - force_lag_s))
    first = scenario.skills[0]
    before = t < first.t_start
    xy[before] = center + first.position(0.0)
    fz[before] = 0.0
    omega[before] = first.omega
    return Run(t, eta, omega, xy, fz)


def by_name(results: list[dict]) -> dict[str, dict]:
    return {r["name"]: r for r in results}


# --- the shape of the results -----------------------------------------------------------------


def test_one_json_ready_dict_per_skill_in_order_with_the_spec_keys(tiny):
    results = perfect(tiny).metrics(tiny)
    assert [r["name"] for r in results] == ["A", "B"]
    for r in results:
        assert set(r) == SPEC_KEYS | EXTRA_KEYS
        for key, value in r.items():
            if key == "name":
                assert type(value) is str
            elif key == "learned":
                assert type(value) is bool
            elif key == "hands_off_samples":
                assert type(value) is int
            else:
                assert value is None or type(value) is float, (key, type(value))
    json.loads(json.dumps(results, allow_nan=False))
    assert [r["t_start"] for r in results] == [0.0, 10.0]
    assert [r["omega_true"] for r in results] == [2.0, 3.0]


def test_mismatched_lengths_are_rejected(tiny):
    run = perfect(tiny)
    with pytest.raises(ValueError, match="eta"):
        skill_metrics(tiny, run.t, run.eta[:-1], run.omega, run.xy, run.fz)
    with pytest.raises(ValueError, match="xy"):
        skill_metrics(tiny, run.t, run.eta, run.omega, run.xy[:, :1], run.fz)


# --- motion and force errors after the best shift ---------------------------------------------


def test_perfect_reproduction_with_a_phase_shift_has_zero_error_and_finds_each_shift(tiny):
    results = by_name(perfect(tiny, motion_lag_s=0.25, force_lag_s=0.1).metrics(tiny))
    for r in results.values():
        assert r["motion_rmse_m"] < 1e-4
        assert r["force_rmse_n"] < 1e-2
        # the shape at t + τ matches the sample at t: a lag d gives τ = −d
        assert r["motion_shift_s"] == pytest.approx(-0.25, abs=1e-3)
        assert r["force_shift_s"] == pytest.approx(-0.1, abs=1e-3)
        assert r["learned"] is True
    assert [r["hands_off_samples"] for r in results.values()] == [400, 300]


def test_unshifted_comparison_would_fail_so_the_shift_matters(tiny):
    # a quarter-period lag: a pointwise comparison gives 5 cm·√2 on A; the shifted one gives ~0
    lag = 0.25 * 2 * math.pi / 2.0
    a = by_name(perfect(tiny, motion_lag_s=lag, force_lag_s=lag).metrics(tiny))["A"]
    assert a["motion_rmse_m"] < 1e-4
    assert a["force_rmse_n"] < 1e-2
    assert a["motion_shift_s"] == pytest.approx(-lag, abs=1e-3)


def test_a_lag_beyond_half_a_period_is_wrapped_into_plus_minus_half_a_period(tiny):
    period_a = 2 * math.pi / 2.0
    a = by_name(perfect(tiny, motion_lag_s=0.8 * period_a).metrics(tiny))["A"]
    assert a["motion_rmse_m"] < 1e-4
    assert a["motion_shift_s"] == pytest.approx(0.2 * period_a, abs=1e-3)
    assert abs(a["motion_shift_s"]) <= period_a / 2


def test_a_circle_5_mm_too_large_has_a_5_mm_rmse(tiny):
    gain = 0.055 / 0.05
    a = by_name(perfect(tiny, motion_lag_s=0.3, radius_gain=gain).metrics(tiny))["A"]
    assert a["motion_rmse_m"] == pytest.approx(0.005, abs=5e-5)
    assert a["learned"] is True  # 5 mm is within the 1 cm criterion


def test_the_reference_is_absolute_around_the_scenario_centre(tiny):
    run = perfect(tiny)
    run.xy = run.xy - np.array(tiny.center)  # student's path given as offsets: 45 cm off
    a = by_name(run.metrics(tiny))["A"]
    # ≈ |centre| (not exactly: the best shift trims a little over a non-whole number of periods)
    assert a["motion_rmse_m"] == pytest.approx(math.hypot(*tiny.center), rel=0.05)
    assert a["learned"] is False


def test_motion_error_over_one_centimetre_is_not_learned(tiny):
    run = perfect(tiny, radius_gain=0.065 / 0.05)  # 15 mm too large
    a = by_name(run.metrics(tiny))["A"]
    assert a["motion_rmse_m"] == pytest.approx(0.015, abs=1e-4)
    assert a["learned"] is False
    # the same run with a looser motion criterion would pass: the motion error is what failed it
    loose = by_name(run.metrics(tiny, criteria=SkillCriteria(motion_rmse_m=0.02)))["A"]
    assert loose["learned"] is True


def test_force_error_over_two_newtons_is_not_learned(tiny):
    run = perfect(tiny)
    hands_off_b = (run.t >= 15.0) & (run.t < 18.0)
    run.fz[hands_off_b] += 3.0  # presses 3 N too little on B during hands-off
    results = by_name(run.metrics(tiny))
    # ≈ 3 N: over 1.4 periods the best shift can trade a little of the offset for phase error
    assert results["B"]["force_rmse_n"] == pytest.approx(3.0, abs=0.1)
    assert results["B"]["learned"] is False
    assert results["A"]["learned"] is True
    loose = by_name(run.metrics(tiny, criteria=SkillCriteria(force_rmse_n=3.5)))["B"]
    assert loose["learned"] is True


def test_errors_are_measured_over_the_hands_off_window_only(tiny):
    run = perfect(tiny)
    demo_a = (run.t >= 0.0) & (run.t < 6.0)
    run.xy[demo_a] += 0.05  # the student is far off while still being taught: irrelevant
    run.fz[demo_a] += 20.0
    a = by_name(run.metrics(tiny))["A"]
    assert a["motion_rmse_m"] < 1e-4
    assert a["force_rmse_n"] < 1e-2
    assert a["learned"] is True


def test_jittered_unsorted_sample_times_are_handled(tiny, rng):
    t = np.arange(-0.5, tiny.duration_s, DT)
    t = t + rng.uniform(-0.003, 0.003, t.size)
    run = perfect(tiny, motion_lag_s=0.2, force_lag_s=0.05, t=t)
    order = rng.permutation(t.size)
    results = by_name(run.cut(order).metrics(tiny))
    for r in results.values():
        assert r["motion_rmse_m"] < 1e-4
        assert r["motion_shift_s"] == pytest.approx(-0.2, abs=1e-3)
        assert r["force_shift_s"] == pytest.approx(-0.05, abs=1e-3)
        assert r["learned"] is True
    assert results["A"]["t_autonomous"] == pytest.approx(3.0, abs=0.01)


# --- autonomy ---------------------------------------------------------------------------------


def test_eta_rising_at_a_known_time_gives_t_autonomous_and_cycles(tiny):
    run = perfect(tiny, learn_s=2.5)
    results = by_name(run.metrics(tiny))
    assert results["A"]["t_autonomous"] == 2.5
    assert results["A"]["cycles_to_learn"] == pytest.approx(2.5 * 2.0 / (2 * math.pi), abs=1e-12)
    # B starts at 10 s while η is still 1 from A's hands-off; η drops, then rises at 12.5 s
    assert results["B"]["t_autonomous"] == 12.5
    assert results["B"]["cycles_to_learn"] == pytest.approx(2.5 * 3.0 / (2 * math.pi), abs=1e-12)
    assert results["B"]["eta_min_demo"] == 0.0  # the drop at the skill change is visible


def test_eta_exactly_at_the_threshold_counts_and_just_below_does_not(tiny):
    run = perfect(tiny)
    rise = (run.t >= 2.0) & (run.t < 3.0)
    run.eta[rise] = 0.989
    run.eta[run.t == 2.5] = 0.99
    a = by_name(run.metrics(tiny))["A"]
    assert a["t_autonomous"] == 2.5
    assert a["eta_min_demo"] == 0.0


def test_a_skill_never_reaching_eta_099_has_no_t_autonomous_nor_cycles(tiny):
    run = perfect(tiny)
    b = (run.t >= 10.0) & (run.t < 18.0)
    run.eta[b] = np.minimum(run.eta[b], 0.98)
    results = by_name(run.metrics(tiny))
    assert results["B"]["t_autonomous"] is None
    assert results["B"]["cycles_to_learn"] is None
    assert results["B"]["learned"] is False
    assert results["B"]["eta_min_demo"] == 0.0  # over the whole demo window
    assert results["B"]["motion_rmse_m"] < 1e-4  # the other figures are still reported
    assert results["A"]["learned"] is True


def test_autonomy_reached_only_in_hands_off_is_reported_but_not_learned(tiny):
    # η ≥ 0.99 from the first hands-off sample on: it holds, but was not reached during the demo
    a = by_name(perfect(tiny, learn_s=6.0).metrics(tiny))["A"]
    assert a["t_autonomous"] == 6.0
    assert a["eta_min_hands_off"] == 1.0
    assert a["learned"] is False
    late = by_name(perfect(tiny, learn_s=7.5).metrics(tiny))["A"]
    assert late["t_autonomous"] == 7.5
    assert late["cycles_to_learn"] == pytest.approx(7.5 * 2.0 / (2 * math.pi))


def test_eta_dipping_below_09_in_hands_off_is_not_learned(tiny):
    run = perfect(tiny)
    run.eta[(run.t >= 8.0) & (run.t < 8.2)] = 0.85
    results = by_name(run.metrics(tiny))
    assert results["A"]["eta_min_hands_off"] == 0.85
    assert results["A"]["learned"] is False
    assert results["B"]["learned"] is True


def test_eta_staying_above_09_in_hands_off_is_still_learned(tiny):
    run = perfect(tiny)
    run.eta[(run.t >= 8.0) & (run.t < 8.2)] = 0.92
    a = by_name(run.metrics(tiny))["A"]
    assert a["eta_min_hands_off"] == 0.92
    assert a["learned"] is True
