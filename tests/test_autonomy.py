"""The autonomy law of P1 (18)-(21) on its own."""

from __future__ import annotations

import numpy as np
import pytest

from student_station.autonomy import (
    AutonomyConfig,
    AutonomyLaw,
    eta_rate,
    intention,
    step_eta,
    unconfidence,
)
from student_station.reference import Reference

DT = 0.001
CFG = AutonomyConfig()
ZERO = np.zeros(3)


def run(eta0, f_d, x_err=ZERO, f_err=ZERO, e_m=ZERO, seconds=10.0, cfg=CFG):
    eta, out = eta0, []
    for _ in range(int(seconds / DT)):
        I_h = intention(f_d, cfg)
        I_s = unconfidence(eta, e_m, x_err, f_err, cfg)
        eta = step_eta(eta, I_h, I_s, DT, cfg)
        out.append(eta)
    return np.array(out)


def test_defaults_are_table_2():
    assert (CFG.lambda_1, CFG.lambda_2, CFG.lambda_3, CFG.lambda_4) == (25.0, 0.04, 0.06, 5.0)
    assert (CFG.rho, CFG.epsilon) == (0.8, 0.01)


def test_eta_rises_to_one_when_errors_are_small_and_no_force_is_applied():
    eta = run(0.0, ZERO, x_err=np.array([0.005, 0, 0]), f_err=np.array([0, 0, 0.5]))
    assert eta[-1] == 1.0
    # from 0 the rise is ε-seeded then exponential at 1/ρ: t = ρ ln(1 + 1/(ερ)) ≈ 3.9 s at I = 0
    t_one = np.argmax(eta >= 1.0) * DT
    assert 3.5 < t_one < 5.0
    assert np.all(np.diff(eta) >= 0.0)


def test_eta_falls_near_zero_within_two_seconds_when_the_operator_pushes_harder_than_lambda_1():
    for push in (1.5 * CFG.lambda_1, 3.0 * CFG.lambda_1):
        eta = run(1.0, np.array([0.0, push, 0.0]), seconds=2.0)
        assert eta[-1] < 0.01, push


def test_a_push_below_lambda_1_does_not_take_the_lead():
    eta = run(1.0, np.array([0.0, 0.5 * CFG.lambda_1, 0.0]), seconds=5.0)
    assert eta.min() == 1.0


def test_eta_moves_the_way_p1_18_says_under_any_inputs():
    """η rises exactly when the operator's intention and the robot's unconfidence together stay
    below 1, and a harder push or a larger error never leaves it higher."""
    rng = np.random.default_rng(3)
    for _ in range(5000):
        eta = float(rng.uniform(0.01, 0.99))
        f, x, e, g = (rng.normal(0.0, s, 3) for s in (40.0, 0.05, 0.03, 5.0))
        I_h, I_s = intention(f, CFG), unconfidence(eta, e, x, g, CFG)
        nxt = step_eta(eta, I_h, I_s, 0.001, CFG)
        if abs(I_h + I_s - 1.0) > 1e-6:
            assert (nxt > eta) == (I_h + I_s < 1.0), (eta, I_h, I_s, nxt)
        harder = step_eta(eta, intention(2.0 * f, CFG), I_s, 0.001, CFG)
        worse = step_eta(eta, I_h, unconfidence(eta, 2 * e, 2 * x, 2 * g, CFG), 0.001, CFG)
        assert harder <= nxt and worse <= nxt


def test_epsilon_keeps_eta_from_sticking_at_zero():
    assert eta_rate(0.0, 0.0, 0.0, CFG) == pytest.approx(CFG.epsilon)
    without = AutonomyConfig(epsilon=1e-9)
    assert run(0.0, ZERO, seconds=5.0, cfg=without)[-1] < 1e-6  # ε → 0: stuck
    assert run(0.0, ZERO, seconds=5.0)[-1] == 1.0


def test_held_at_the_bounds():
    assert eta_rate(0.0, 5.0, 0.0, CFG) == 0.0  # cannot go below 0
    assert eta_rate(1.0, 0.0, 0.0, CFG) == 0.0  # cannot go above 1
    assert eta_rate(1.0, 2.0, 0.0, CFG) < 0.0  # but can leave 1 downwards


def test_large_learning_errors_keep_the_human_in_the_lead():
    # a learned shape 8 cm off (more than λ3) or a force 10 N off (more than λ4): η stays at 0
    assert run(0.0, ZERO, x_err=np.array([0.08, 0, 0]))[-1] == 0.0
    assert run(0.0, ZERO, f_err=np.array([0, 0, 10.0]))[-1] == 0.0
    # the oscillator error counts only while the human leads: (1 − η) in (21)
    e = np.array([0.05, 0.0, 0.0])
    assert unconfidence(0.0, e, ZERO, ZERO, CFG) > 1.0
    assert unconfidence(1.0, e, ZERO, ZERO, CFG) == 0.0


def test_the_law_as_the_stations_autonomy_source_ignores_non_finite_inputs():
    law = AutonomyLaw(AutonomyConfig(eta0=0.7))
    ref = Reference(np.zeros(3), ZERO, ZERO, np.zeros(3), 2.0, ZERO)
    assert law.step(np.array([np.nan, 0, 0]), ref, np.zeros(3), np.zeros(3), DT) == 0.7
    assert law.step(ZERO, ref, np.zeros(3), np.zeros(3), DT) > 0.7
    assert law.terms.eta == law.eta


@pytest.mark.parametrize(
    "field, value", [("lambda_1", 0.0), ("rho", -1.0), ("epsilon", 0.0), ("eta0", 1.5)]
)
def test_bad_parameters_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        AutonomyConfig(**{field: value})


def test_a_frequency_still_settling_keeps_the_human_in_the_lead():
    """Ω moving by more than λ_Ω per period keeps η at 0 (its fit error alone would not)."""
    still = 3.0 * CFG.lambda_omega
    assert unconfidence(0.0, ZERO, ZERO, ZERO, CFG, still) > 1.0
    assert unconfidence(1.0, ZERO, ZERO, ZERO, CFG, still) == 0.0  # (1 − η): frozen at η = 1
    assert unconfidence(0.0, ZERO, ZERO, ZERO, CFG, 0.1 * CFG.lambda_omega) < 0.05


def test_a_stalled_step_never_raises_eta_but_the_operator_still_takes_the_lead():
    """``stalled``: the tracking errors a stall leaves do not move η, and no error at all does
    not raise it either (confidence is not judged through a stall); the operator's force
    lowers it as ever."""
    ref = Reference(np.zeros(3), ZERO, ZERO, np.zeros(3), 2.0, ZERO)
    small = np.array([0.03, 0.0, 0.0])  # a tracking error the law tolerates: I_s = 1/16
    lag = np.array([0.1, 0.0, 0.0])  # the SR 10 cm behind its reference, as a stall leaves it
    law = AutonomyLaw(AutonomyConfig(eta0=0.5))
    law.step(ZERO, ref, small, np.zeros(3), DT)
    eta = law.eta
    assert eta > 0.5 and 0.0 < law.terms.I_s < 1.0  # rising on a small error
    for x in (lag, np.zeros(3)):
        for _ in range(200):
            law.step(ZERO, ref, x, np.zeros(3), DT, stalled=True)
        assert law.eta == eta and law.terms.I_s == 1.0
    for _ in range(200):  # the same lag, not a stall's: the law hands the lead back
        law.step(ZERO, ref, lag, np.zeros(3), DT)
    assert law.eta < eta - 0.05
    pushed = AutonomyLaw(AutonomyConfig(eta0=1.0))
    for _ in range(500):  # the operator pushes 50 N through a station stalling all along
        pushed.step(np.array([50.0, 0.0, 0.0]), ref, np.zeros(3), np.zeros(3), DT, stalled=True)
    assert pushed.eta < 0.1
