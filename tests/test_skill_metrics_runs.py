"""Per-skill learning metrics, continued: the learned frequency, runs cut short and missing
samples, the reference scenario and the summary table."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from common.scenario import Scenario, default_scenario_path, load_scenario
from common.skill_metrics import SUMMARY_HEADER, skill_metrics, summary_rows
from tests.test_skill_metrics import Run, by_name, perfect, tiny_scenario


@pytest.fixture(scope="module")
def tiny() -> Scenario:
    return tiny_scenario()


# --- the learned frequency ---------------------------------------------------------------------


def test_omega_learned_is_the_hands_off_mean(tiny):
    run = perfect(tiny)
    demo_a = (run.t >= 0.0) & (run.t < 6.0)
    hands_off_a = (run.t >= 6.0) & (run.t < 10.0)
    run.omega[demo_a] = 5.0  # wildly off while learning: not what the robot reproduces
    ramp = np.linspace(1.9, 2.3, np.count_nonzero(hands_off_a))
    run.omega[hands_off_a] = ramp
    a = by_name(run.metrics(tiny))["A"]
    assert a["omega_learned"] == pytest.approx(float(np.mean(ramp)), abs=1e-12)
    assert a["omega_error"] == pytest.approx(abs(np.mean(ramp) - 2.0) / 2.0, abs=1e-12)


def test_omega_learned_falls_back_to_the_last_demo_value(tiny):
    run = perfect(tiny)
    run.omega[(run.t >= 0.0) & (run.t < 6.0)] = np.linspace(1.0, 1.8, 600)
    a = by_name(run.cut(run.t < 5.0).metrics(tiny))["A"]
    assert a["omega_learned"] == pytest.approx(1.0 + 0.8 * 499 / 599, abs=1e-12)
    assert a["omega_error"] == pytest.approx(abs(a["omega_learned"] - 2.0) / 2.0)


# --- runs cut short and missing samples --------------------------------------------------------


def test_a_run_cut_short_mid_hands_off_is_not_learned_and_reports_partial_figures(tiny):
    run = perfect(tiny, motion_lag_s=0.1)
    run = run.cut(run.t < 7.0)
    results = by_name(run.metrics(tiny))
    a, b = results["A"], results["B"]
    assert a["learned"] is False
    assert a["t_autonomous"] == 3.0
    assert a["hands_off_samples"] == 100
    assert a["motion_rmse_m"] < 1e-4  # measured over the second it ran
    assert a["motion_shift_s"] == pytest.approx(-0.1, abs=1e-3)
    assert a["omega_learned"] == 2.0
    # B never ran
    assert b["learned"] is False
    for key in (
        "t_autonomous",
        "cycles_to_learn",
        "omega_learned",
        "motion_rmse_m",
        "force_rmse_n",
        "motion_shift_s",
        "force_shift_s",
        "eta_min_demo",
        "eta_min_hands_off",
        "omega_error",
    ):
        assert b[key] is None, key
    assert b["hands_off_samples"] == 0
    json.dumps(list(results.values()), allow_nan=False)


def test_coverage_of_the_hands_off_window_decides_at_95_percent(tiny):
    run = perfect(tiny)
    # A's hands-off window is 6-10 s: stopping at 9.9 s covers 97.5 %, at 9.7 s 92.5 %
    assert by_name(run.cut(run.t < 9.9).metrics(tiny))["A"]["learned"] is True
    assert by_name(run.cut(run.t < 9.7).metrics(tiny))["A"]["learned"] is False


def test_an_empty_series_gives_none_everywhere_without_crashing(tiny):
    empty = np.zeros(0)
    results = skill_metrics(tiny, empty, empty, empty, np.zeros((0, 2)), empty)
    assert [r["learned"] for r in results] == [False, False]
    assert all(r["t_autonomous"] is None and r["motion_rmse_m"] is None for r in results)


def test_nan_rows_are_ignored(tiny, rng):
    run = perfect(tiny, motion_lag_s=0.15, force_lag_s=0.05)
    gone = np.zeros(run.t.size, dtype=bool)
    gone[rng.choice(run.t.size, 40, replace=False)] = True
    gone[run.t == 3.0] = False  # keep the exact rise sample so t_autonomous is unchanged
    clean = by_name(run.cut(~gone).metrics(tiny))
    spoiled = Run(run.t.copy(), run.eta.copy(), run.omega.copy(), run.xy.copy(), run.fz.copy())
    spoiled.eta[gone] = np.nan
    spoiled.omega[gone] = np.nan
    spoiled.xy[gone] = np.nan
    spoiled.fz[gone] = np.nan
    spoiled.t[gone & (np.arange(run.t.size) % 2 == 0)] = np.nan  # some without a time at all
    got = by_name(spoiled.metrics(tiny))
    for name in ("A", "B"):
        assert got[name]["learned"] is True
        for key, value in clean[name].items():
            if isinstance(value, float):
                assert got[name][key] == pytest.approx(value, abs=1e-9), (name, key)
            else:
                assert got[name][key] == value, (name, key)


def test_a_long_gap_in_hands_off_is_not_covered(tiny):
    run = perfect(tiny)
    gap = (run.t >= 7.0) & (run.t < 8.0)  # a quarter of A's hands-off missing
    run.xy[gap] = np.nan
    a = by_name(run.metrics(tiny))["A"]
    assert a["motion_rmse_m"] < 1e-4
    assert a["hands_off_samples"] == 300
    assert a["learned"] is False


# --- the reference scenario and the table ------------------------------------------------------


def test_paper_scenario_is_scored_quickly():
    paper = load_scenario(default_scenario_path())
    run = perfect(paper, motion_lag_s=0.4, force_lag_s=0.3, learn_s=12.0)
    start = time.perf_counter()
    results = run.metrics(paper)
    elapsed = time.perf_counter() - start
    assert [r["name"] for r in results] == ["S1", "S2", "S3", "S4", "S5"]
    for r, skill in zip(results, paper.skills, strict=True):
        assert r["learned"] is True, r["name"]
        assert r["hands_off_samples"] == 1000
        assert r["motion_rmse_m"] < 1e-4
        assert r["motion_shift_s"] == pytest.approx(-0.4, abs=1e-3)
        assert r["force_shift_s"] == pytest.approx(-0.3, abs=1e-3)
        assert r["cycles_to_learn"] == pytest.approx(12.0 * skill.omega / (2 * math.pi))
    assert elapsed < 3.0, f"scoring the paper scenario took {elapsed:.2f} s"


def test_summary_rows_are_strings_with_units_and_dashes_for_missing(tiny):
    run = perfect(tiny, radius_gain=0.055 / 0.05)
    run = run.cut(run.t < 12.0)
    rows = summary_rows(run.metrics(tiny))
    assert len(rows) == 2
    assert all(len(row) == len(SUMMARY_HEADER) for row in rows)
    assert all(isinstance(cell, str) for row in rows for cell in row)
    a, b = rows
    assert a[:3] == ("A", "yes", f"{3.0 * 2.0 / (2 * math.pi):.1f}")
    assert a[3] == "2.00 / 2.00"
    assert a[4] == "5.0 mm"
    assert a[5] == "0.00 N"
    assert a[6] == "0.00"
    assert b[:3] == ("B", "no", "—")
    assert b[4] == "—" and b[5] == "—"


def test_autonomy_carried_over_from_the_skill_before_does_not_count_as_learned_at_once(tiny):
    """At a skill change η is still 1 until the operator's push brings it down: t_autonomous is
    when it comes back to 0.99, not the skill's first sample."""
    scenario = tiny
    s = scenario.skills[1]
    t = np.arange(0.0, scenario.duration_s, 0.01)
    eta = np.ones_like(t)
    dip = (t >= s.t_start + 0.5) & (t < s.t_start + 4.0)
    eta[dip] = 0.0
    xy = np.tile(scenario.center, (t.size, 1))
    out = skill_metrics(scenario, t, eta, np.full(t.size, s.omega), xy, np.zeros(t.size))[1]
    assert out["t_autonomous"] == pytest.approx(s.t_start + 4.0, abs=0.011)
    assert out["eta_min_demo"] == 0.0
