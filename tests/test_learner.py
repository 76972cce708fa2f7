"""The online learner on synthetic demonstrations with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.metrics import shifted_rmse
from student_station.learner import LearnerConfig, SkillLearner, SkillPlayer
from student_station.learner.config import RLSConfig
from student_station.learner.learner import MAX_FILL_S
from tests.synthetic import amplitude, clean, demonstration, force_range

DT = 0.001


def run(learner, x, f, eta=0.0):
    n = len(x)
    out = {"Omega": np.empty(n), "x_ref": np.empty((n, 3)), "f_ref": np.empty((n, 3))}
    for i in range(n):
        o = learner.step(x[i], f[i], eta, DT)
        out["Omega"][i], out["x_ref"][i], out["f_ref"][i] = o.Omega, o.x_ref, o.f_ref
    return out


def settle_periods(Omega, omega, tol=0.02):
    """Periods after which Ω stays within ``tol`` of the truth for good."""
    off = np.abs(Omega / omega - 1.0) > tol
    return (np.nonzero(off)[0].max() + 1) * DT * omega / (2 * math.pi) if off.any() else 0.0


CASES = [
    ("circle", 1.2),
    ("circle", 2.4),
    ("circle", 3.5),
    ("line", 1.2),
    ("line", 3.1),
    ("line", 3.5),
    ("eight_y", 1.5),
    ("eight_y", 3.5),
    ("eight_x", 1.3),
    ("eight_x", 2.4),
    ("two_harmonics", 1.2),
    ("two_harmonics", 3.5),
]


@pytest.fixture(scope="module", params=CASES, ids=[f"{s}-{w}" for s, w in CASES])
def learned(request):
    shape, omega = request.param
    periods = 10
    t, x, f = demonstration(shape, omega, periods * 2 * math.pi / omega, np.random.default_rng(7))
    learner = SkillLearner(LearnerConfig(), DT)
    return shape, omega, t, learner, run(learner, x, f)


def test_frequency_is_found_within_4_periods_and_stays(learned):
    shape, omega, _, learner, out = learned
    assert settle_periods(out["Omega"], omega) <= 4.0
    if shape == "line":  # the idle x axis must not pin Ω to the floor
        assert not learner.active[0] and learner.active[1]


def test_shape_and_force_are_reproduced_after_convergence(learned):
    shape, omega, t, _, out = learned
    n2 = int(round(2 * 2 * math.pi / omega / DT))  # the last two periods
    x_true, f_true = clean(shape, omega, t[-n2:])
    shift = n2 // 8
    motion, _ = shifted_rmse(x_true[:, :2], out["x_ref"][-n2:, :2], shift)
    force, _ = shifted_rmse(f_true[:, 2], out["f_ref"][-n2:, 2], shift)
    assert motion < 0.015 * amplitude(shape)
    assert force < 0.01 * force_range(shape)


def relearn_errors(rls: RLSConfig):
    """Circle at 2.4 rad/s, then a figure-eight along x at 1.5: shape error per new period."""
    rng = np.random.default_rng(3)
    _, xa, fa = demonstration("circle", 2.4, 8 * 2 * math.pi / 2.4, rng)
    tb, xb, fb = demonstration("eight_x", 1.5, 8 * 2 * math.pi / 1.5, rng)
    learner = SkillLearner(LearnerConfig(rls=rls), DT)
    run(learner, xa, fa)
    out = run(learner, xb, fb)
    n = int(round(2 * math.pi / 1.5 / DT))
    errors = []
    pad = n // 4
    for k in range(7):
        seg = slice(k * n, (k + 1) * n)
        ref = out["x_ref"][seg, :2]
        x_true, _ = clean("eight_x", 1.5, np.arange(-pad, len(ref) + pad) * DT + tb[seg][0])
        padded = np.vstack((np.repeat(ref[:1], pad, 0), ref, np.repeat(ref[-1:], pad, 0)))
        err, _ = shifted_rmse(x_true[:, :2], padded, pad)
        errors.append(err / amplitude("eight_x"))
    return np.array(errors), out["Omega"]


def test_a_new_demonstration_is_relearned_within_5_periods():
    errors, Omega = relearn_errors(RLSConfig())
    assert settle_periods(Omega, 1.5) <= 5.0
    assert errors[4] < 0.015  # the fifth period of the new skill is reproduced
    fixed, _ = relearn_errors(RLSConfig(fixed_k=RLSConfig().k_periods[1]))
    assert fixed[4] > 3 * errors[4]  # long memory only: measurably slower


def test_eta_one_freezes_learning_while_the_reference_keeps_playing():
    rng = np.random.default_rng(1)
    _, x, f = demonstration("circle", 2.4, 6 * 2 * math.pi / 2.4, rng)
    learner = SkillLearner(LearnerConfig(), DT)
    run(learner, x, f)
    before = (
        learner.rls.W.copy(),
        learner.afo.omega.copy(),
        learner.afo.alpha.copy(),
        learner.afo.beta.copy(),
        learner.Omega,
        learner.rls.P.copy(),
    )
    # a different demonstration now, but with η = 1 nothing may be learned from it
    _, x2, f2 = demonstration("eight_y", 1.5, 3.0, rng)
    out = run(learner, x2, f2, eta=1.0)
    after = (
        learner.rls.W,
        learner.afo.omega,
        learner.afo.alpha,
        learner.afo.beta,
        learner.Omega,
        learner.rls.P,
    )
    for a, b in zip(before, after, strict=True):
        assert np.array_equal(a, b)
    # the reference keeps playing the learned circle
    r = np.linalg.norm(out["x_ref"][500:, :2] - np.array([0.45, 0.0]), axis=1)
    assert np.abs(r - 0.08).max() < 0.004
    assert np.ptp(out["x_ref"][:, 0]) > 0.1


def test_the_learned_state_names_what_moves():
    rng = np.random.default_rng(6)
    _, x, f = demonstration("line", 3.1, 6 * 2 * math.pi / 3.1, rng)
    learner = SkillLearner(LearnerConfig(), DT)
    run(learner, x, f)
    assert learner.Omega == pytest.approx(3.1, rel=0.02)
    assert list(learner.active[:3]) == [False, True, False]  # only y moves
    assert learner.afo.amplitude()[1] == pytest.approx(0.08, rel=0.05)


def test_skill_player_reproduces_the_learner_reference():
    rng = np.random.default_rng(2)
    _, x, f = demonstration("eight_y", 1.5, 8 * 2 * math.pi / 1.5, rng)
    learner = SkillLearner(LearnerConfig(), DT)
    run(learner, x, f)
    player = SkillPlayer(learner.skill())
    for _ in range(3000):  # frozen learner and player: the same reference, step for step
        o = learner.step(x[-1], f[-1], 1.0, DT)
        xr, xdr, _, fr = player.step(DT)
        assert np.allclose(xr, o.x_ref, atol=1e-12) and np.allclose(fr, o.f_ref, atol=1e-12)


def test_omega_settle_reports_a_frequency_still_moving_after_a_switch():
    """|Ω − Ω half a period ago| / Ω: large while Ω acquires a new skill, small once settled."""
    rng = np.random.default_rng(1)
    _, x1, f1 = demonstration("circle", 2.4, 20.0, rng)
    _, x2, f2 = demonstration("eight_y", 1.5, 30.0, rng)
    learner = SkillLearner(LearnerConfig(), DT)
    settle = []
    for x, f in ((x1, f1), (x2, f2)):
        for i in range(len(x)):
            settle.append(learner.step(x[i], f[i], 0.0, DT).omega_settle)
    settle = np.array(settle)
    n1 = len(x1)
    assert settle[n1 - 3000 : n1].max() < 0.01  # the circle: settled
    assert settle[n1 : n1 + 6000].max() > 0.05  # the switch: Ω moves by more than 5%
    assert settle[-5000:].max() < 0.01  # the figure-eight: settled again


def run_with_stalls(learner, x, f, rng):
    """Feed the samples with stalls of 20-80 ms every 0.2-0.6 s, as a station coasting through
    VM stalls does: the sample after a stall comes with the whole span as its ``dt``. Returns
    Ω and x_ref at the samples seen (NaN where missed) and the fraction missed."""
    n = len(x)
    Omega, x_ref = np.full(n, np.nan), np.full((n, 3), np.nan)
    i, missed, stall_at = 0, 0, int(rng.uniform(200, 600))
    while i < n:
        span = 1
        if i >= stall_at:
            gap = min(int(rng.uniform(20, 80)), n - 1 - i)
            i, missed, span = i + gap, missed + gap, gap + 1
            stall_at = i + int(rng.uniform(200, 600))
        o = learner.step(x[i], f[i], 0.0, span * DT)
        Omega[i], x_ref[i] = o.Omega, o.x_ref
        i += 1
    return Omega, x_ref, missed / n


@pytest.mark.parametrize("shape,omega", [("circle", 2.4), ("line", 3.1)])
def test_missed_samples_keep_the_learner_on_the_demonstration_clock(shape, omega):
    """A tenth of the samples missed in stalls: without the gaps filled in, Ω came out 12-14%
    high (the learner's clock ran slow by what it missed) and the reference lost its phase."""
    t, x, f = demonstration(shape, omega, 12 * 2 * math.pi / omega, np.random.default_rng(7))
    learner = SkillLearner(LearnerConfig(), DT)
    Omega, x_ref, missed = run_with_stalls(learner, x, f, np.random.default_rng(1))
    assert missed > 0.08
    seen = ~np.isnan(Omega)
    held = Omega[np.maximum.accumulate(np.where(seen, np.arange(len(t)), 0))]  # Ω over stalls
    assert held[-1] == pytest.approx(omega, rel=0.005)
    assert settle_periods(held, omega) <= 5.0
    # the reference at the same instants as the truth: no time shift allowed (phase kept)
    full = run(SkillLearner(LearnerConfig(), DT), x, f)
    n2 = int(round(2 * 2 * math.pi / omega / DT))
    x_true, _ = clean(shape, omega, t[-n2:])
    last = seen[-n2:]

    def same_time(ref):
        d = x_true[last, :2] - ref[-n2:][last, :2]
        return np.sqrt(np.mean(np.sum(d * d, axis=1))) / amplitude(shape)

    assert same_time(x_ref) < same_time(full["x_ref"]) + 0.005


def test_a_gap_before_the_first_sample_or_over_the_fill_limit_is_not_filled():
    """Only a gap with a sample before it and no longer than MAX_FILL_S is filled in: the
    phase then moves over the whole span, otherwise over one period (η = 1: nothing learned,
    Ω fixed, so the phase moves by exactly Ω dt)."""
    learner = SkillLearner(LearnerConfig(), DT)
    x, f = np.array([0.45, 0.0, 0.2]), np.array([0.0, 0.0, -10.0])
    Omega = learner.Omega
    for span, moved in ((5 * DT, DT), (0.1, 0.1), (2 * MAX_FILL_S, DT), (2.5 * DT, 2.5 * DT)):
        s0 = learner.s
        learner.step(x, f, 1.0, span)
        assert learner.s - s0 == pytest.approx(Omega * moved, rel=1e-9), span
