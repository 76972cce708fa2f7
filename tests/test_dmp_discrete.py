"""The discrete DMP of P2 (6)-(10) and its chaining (12)-(13): fitted strokes reproduce their
demonstration, converge, mirror and generalise; segments join without a jump;
the integration against RK4; the strokes of a noisy back-and-forth demonstration."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from student_station.dmp import (
    Canonical,
    DiscreteBasis,
    DiscreteDMP,
    DMPConfig,
    Segment,
    StrokeSequence,
    average_stroke,
    fit_forcing,
    phase,
    scaled_dims,
    smooth_derivatives,
    split_strokes,
    strokes,
)
from student_station.dmp.dmp import dmp_step

DT = 0.001
TAU = 2.4  # s, one stroke
A = 0.12  # m, its length
CFG = DMPConfig()


def min_jerk(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def stroke_t():
    return np.arange(round(TAU / DT) + 1) * DT


# name: (demonstration on stroke_t(), scaled, amplitude, measured: max error / amplitude,
# |p − p_g| once x < 0.01)
SHAPES = {
    "min_jerk": (lambda u: -A / 2 + A * min_jerk(u), True, A, 1.22e-4, 1.09e-5),
    # overshoots its goal by 19.5% of the stroke at u ≈ 0.77, then comes back
    "overshoot": (
        lambda u: -A / 2 + A * (min_jerk(u) + 15 * u**4 * (1 - u) ** 2),
        True,
        A,
        2.67e-4,
        2.35e-5,
    ),
    # a force held at −5 N with a 1.5 N dip in the middle: p_g = p₀, so unscaled
    "force_dip": (lambda u: -5.0 - 1.5 * np.sin(np.pi * u) ** 2, False, 1.5, 3.99e-4, 3.73e-4),
}


@functools.cache
def fitted(name):
    shape, scaled, amp, _, _ = SHAPES[name]
    t = stroke_t()
    P = shape(t / TAU)[:, None]
    W = fit_forcing(t, P, CFG, (scaled,))
    for a in (t, P, W):  # shared by the tests through the cache
        a.setflags(write=False)
    return t, P, W, (scaled,), amp


def play(W, scaled, p0, goal, tau=TAU, dt=DT):
    dmp = DiscreteDMP(CFG, W, scaled)
    dmp.reset(p0, np.zeros(len(scaled)), goal, tau)
    P, _, _ = dmp.rollout(round(tau / dt), dt)  # P[k] at t = (k + 1) dt
    return P, dmp


def test_the_phase_steps_exactly_and_reaches_x_end_at_tau():
    can = Canonical(CFG.alpha_x)
    can.reset(TAU)
    xs = np.array([can.step(DT) for _ in range(round(TAU / DT))])
    exact = phase(np.arange(1, xs.size + 1) * DT, TAU, CFG.alpha_x)
    assert np.max(np.abs(xs / exact - 1.0)) < 1e-12
    assert xs[-1] == pytest.approx(0.01, rel=1e-12)
    assert can.at(TAU / 2) == pytest.approx(0.1, rel=1e-12)


def test_the_compiled_step_applies_the_basis_forcing_of_7():
    basis = DiscreteBasis(CFG)
    rng = np.random.default_rng(0)
    W = rng.normal(0.0, 50.0, (3, CFG.n_basis))
    dmp = DiscreteDMP(CFG, W, (True, False, True))
    p0, goal = np.array([0.1, -5.0, 0.3]), np.array([0.2, -5.0, 0.1])
    s = np.where([True, False, True], goal - p0, 1.0)
    for x_target in (1.0, 0.3, 0.02):  # at rest on p₀: τ² p̈ = α_z β_z (p_g − p₀) + F s
        dmp.reset(p0, np.zeros(3), goal, TAU)
        dmp.x = x_target
        _, _, pdd = dmp.step(DT)
        expected = CFG.alpha_z * CFG.beta_z * (goal - p0) + basis.forcing(x_target, W) * s
        np.testing.assert_allclose(pdd * TAU**2, expected, rtol=1e-12)
    assert len(dmp_step.signatures) == 1
    # the normalised basis is a partition of unity: equal weights give F = w x
    assert basis.forcing(np.array([0.9, 0.05]), np.full((1, CFG.n_basis), 2.0))[:, 0] == (
        pytest.approx([1.8, 0.1], rel=1e-12)
    )


@pytest.mark.parametrize("name", list(SHAPES))
def test_a_fitted_stroke_reproduces_its_demonstration_and_converges(name):
    t, P, W, scaled, amp = fitted(name)
    R, dmp = play(W, scaled, P[0], P[-1])
    err = np.max(np.abs(R - P[1:])) / amp
    assert err <= 0.01  # 1% of the amplitude at N = 50
    assert err <= 1.5 * SHAPES[name][3]
    while not dmp.done:
        dmp.step(DT)
    assert dmp.x < CFG.x_end and dmp.t_s <= TAU + 2 * DT
    miss = abs(dmp.p[0] - P[-1, 0])
    assert miss < (1e-4 if scaled[0] else 1e-3)  # 0.1 mm (and 1 mN)
    assert miss <= 1.5 * SHAPES[name][4]


def test_swapping_start_and_goal_mirrors_a_scaled_stroke():
    _, P, W, scaled, _ = fitted("overshoot")
    fwd, _ = play(W, scaled, P[0], P[-1])
    back, _ = play(W, scaled, P[-1], P[0])
    assert np.max(np.abs(fwd + back - (P[0] + P[-1]))) <= 1e-12  # measured 0
    assert np.max(np.abs(back - P[-1])) > 0.1  # it did travel the other way


def test_a_new_goal_stretches_a_scaled_stroke_and_shifts_an_unscaled_one():
    _, P, W, scaled, _ = fitted("overshoot")
    base, _ = play(W, scaled, P[0], P[-1])
    far, _ = play(W, scaled, P[0], P[0] + 2.0 * (P[-1] - P[0]))  # a 24 cm stroke
    np.testing.assert_allclose(far - P[0], 2.0 * (base - P[0]), rtol=0, atol=1e-12)
    stretched = P[0] + 2.0 * (P[1:] - P[0])
    assert np.max(np.abs(far - stretched)) / (2 * A) <= 1.5 * SHAPES["overshoot"][3]
    _, F, Wf, fscaled, _ = fitted("force_dip")
    light, _ = play(Wf, fscaled, [-3.0], [-3.0])  # a lighter level: the same dip, shifted
    assert np.max(np.abs(light - (F[1:] + 2.0))) <= 9e-4  # measured 6.0e-4 N


def test_the_scaling_rule_picks_the_stroke_axis_only():
    t = stroke_t()
    u = t / TAU
    P = np.stack(
        [0.4 + 0.0005 * u, -A / 2 + A * min_jerk(u), -5.0 - 1.5 * np.sin(np.pi * u) ** 2], 1
    )
    floor = np.array([1e-3, 1e-3, 0.1])
    assert scaled_dims(P, floor) == (False, True, False)  # x: below the 1 mm floor
    P[:, 0] = 0.4 + 0.002 * u + 0.03 * np.sin(np.pi * u)  # 2 mm of travel in a 3 cm range
    assert scaled_dims(P, floor) == (False, True, False)  # below 10% of the range
    assert scaled_dims(P, floor, ratio=0.05) == (True, True, False)
    with pytest.raises(ValueError, match="p_g != p0"):
        fit_forcing(t, P[:, 2:], CFG, (True,))  # (7) scaled by p_g − p₀ = 0


def test_the_coupling_term_enters_at_the_level_of_f():
    dmp = DiscreteDMP(CFG, np.zeros((2, CFG.n_basis)), (True, False))
    dmp.reset([0.0, -5.0], [0.0, 0.0], [0.0, -5.0], 0.5)
    H = np.array([0.3, -1.0])
    for _ in range(4000):
        dmp.step(DT, H)
    # τ_s v̇ = α_z(β_z(p_g − p) − v) + H settles at p = p_g + H/(α_z β_z)
    np.testing.assert_allclose(dmp.p, [0.0, -5.0] + H / (CFG.alpha_z * CFG.beta_z), atol=1e-9)
    with pytest.raises(ValueError, match="coupling must have shape"):
        dmp.step(DT, np.zeros(3))


def test_semi_implicit_euler_at_1_ms_against_rk4():
    t, P, W, scaled, _ = fitted("overshoot")
    basis, p0, goal = DiscreteBasis(CFG), P[0, 0], P[-1, 0]

    def f(tt, y):  # (ṗ, p̈) of (6) with the exact phase
        F = basis.forcing(phase(tt, TAU, CFG.alpha_x), W)[0] * (goal - p0)
        pdd = (CFG.alpha_z * (CFG.beta_z * (goal - y[0]) - TAU * y[1]) + F) / TAU**2
        return np.array([y[1], pdd])

    y, ref = np.array([p0, 0.0]), []  # RK4 at 1 ms is converged: 3e-12 m from RK4 at 0.1 ms
    for k in range(t.size - 1):
        tk = k * DT
        k1 = f(tk, y)
        k2 = f(tk + DT / 2, y + DT / 2 * k1)
        k3 = f(tk + DT / 2, y + DT / 2 * k2)
        k4 = f(tk + DT, y + DT * k3)
        y = y + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ref.append(y[0])
    ref = np.array(ref)
    err_1ms = np.max(np.abs(play(W, scaled, [p0], [goal])[0][:, 0] - ref))
    err_half = np.max(np.abs(play(W, scaled, [p0], [goal], dt=DT / 2)[0][1::2, 0] - ref))
    assert err_1ms <= 7e-5  # measured 4.69e-5 m (3.9e-4 of the amplitude)
    assert err_1ms / err_half == pytest.approx(2.0, rel=0.05)  # first order, as it should


def rolling_sequence(n_strokes):
    _, P, W, _, _ = fitted("min_jerk")
    Wz = fitted("force_dip")[2]
    W3 = np.vstack([np.zeros(CFG.n_basis), W[0], Wz[0]])  # x idle, y stroke, f_z
    scaled = (False, True, False)
    start, end = np.array([0.4, -A / 2, -5.0]), np.array([0.4, A / 2, -5.0])
    hover = np.array([0.4, -A / 2, 0.0])
    zero = np.zeros((3, CFG.n_basis))
    segs = [
        Segment(zero, start, 1.0, (False, False, False)),  # approach: press to −5 N
        *strokes(W3, scaled, TAU, (start, end), n_strokes),
        Segment(zero, hover, 1.0, (False, False, False)),  # retreat
    ]
    return StrokeSequence(CFG, segs, hover), segs


def test_merged_segments_join_without_a_jump_and_reach_their_goals():
    seq, segs = rolling_sequence(4)
    rows, index, x = [], [], []
    while not seq.done:
        p, pd, pdd, i, xi = seq.step(DT)
        rows.append(np.concatenate([p, pd, pdd]))
        index.append(i)
        x.append(xi)
    rows, index = np.array(rows), np.array(index)
    p, pd, pdd = rows[:, :3], rows[:, 3:6], rows[:, 6:]
    assert list(np.unique(index)) == list(range(len(segs)))
    assert np.all(np.diff(index) >= 0)
    # each tick continues the last one's state: ṗ ← ṗ + dt p̈, p ← p + dt ṗ, also across the
    # boundaries (12), so no segment restarts from anywhere but the previous end
    boundaries = np.flatnonzero(np.diff(index)) + 1
    assert boundaries.size == len(segs) - 1
    jump_p = np.abs(p[1:] - p[:-1] - DT * pd[1:])
    jump_v = np.abs(pd[1:] - pd[:-1] - DT * pdd[1:])
    assert jump_p[boundaries - 1].max() < 1e-12  # no jump
    assert jump_v[boundaries - 1].max() < 1e-9
    assert jump_p.max() < 1e-12 and jump_v.max() < 1e-9
    for k, b in enumerate(boundaries):  # each segment ended close to its goal
        tol = [1e-4, 1e-4, 1e-3] if 0 < k <= 4 else 3e-3  # m, m, N (approach: no forcing)
        assert np.all(np.abs(p[b - 1] - segs[k].goal) < tol)
    assert np.abs(p[boundaries[1:5] - 1, 1]).max() == pytest.approx(A / 2, abs=1e-4)
    assert np.sign(p[boundaries[1:5] - 1, 1]).tolist() == [1, -1, 1, -1]  # alternating ends
    # a stroke ends by its phase (x < 0.01), at τ_s, not by the 1.2 τ_s limit
    stroke_ticks = np.diff(boundaries)[:4]
    assert np.all(np.abs(stroke_ticks - TAU / DT) <= 1)
    assert x[boundaries[1] - 1] < CFG.x_end


def test_a_slow_phase_ends_a_segment_at_1_2_tau():
    cfg = DMPConfig(alpha_x=1.0)  # x(1.2 τ_s) = 0.30, far from 0.01
    dmp = DiscreteDMP(cfg, np.zeros((1, cfg.n_basis)), (True,))
    dmp.reset([0.0], [0.0], [0.1], 0.5)
    ticks = 0
    while not dmp.done:
        dmp.step(DT)
        ticks += 1
    assert abs(ticks - 600) <= 1 and dmp.x > 0.29


def demonstration(rng, n_strokes=6, hold_s=0.5):
    """Back-and-forth min-jerk strokes along y with a 1.5 N force dip per stroke, at rest
    before and after, with 0.1 mm and 0.3 N of white noise; (t, P, true cut times)."""
    t = np.arange(round((2 * hold_s + n_strokes * TAU) / DT) + 1) * DT
    k = np.clip(np.floor((t - hold_s) / TAU), 0, n_strokes - 1)
    u = np.clip((t - hold_s) / TAU - k, 0.0, 1.0)
    u[t < hold_s] = 0.0
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    y = sign * (-A / 2 + A * min_jerk(u))
    fz = -5.0 - 1.5 * np.sin(np.pi * u) ** 2
    P = np.stack([np.full_like(t, 0.4), y, fz], 1)
    P += rng.normal(0.0, 1.0, P.shape) * [1e-4, 1e-4, 0.3]
    return t, P, hold_s + TAU * np.arange(n_strokes + 1)


def test_strokes_are_split_averaged_and_fitted_from_a_noisy_demonstration():
    t, P, cuts = demonstration(np.random.default_rng(3))
    found = split_strokes(t, P[:, 1], v_min=0.005)
    assert len(found) == 6
    edges = np.array([found[0].start, *[s.stop - 1 for s in found]]) * DT
    assert np.max(np.abs(edges - cuts)) <= 0.032  # measured 21 ms
    floor = np.array([1e-3, 1e-3, 0.1])
    s0 = found[0]
    scaled = scaled_dims(smooth_derivatives(t[s0], P[s0], 0.2)[0], floor)
    assert scaled == (False, True, False)
    stroke = average_stroke(t, P, found, scaled)
    assert abs(stroke.tau_s - TAU) <= 0.0045  # measured 3.0 ms
    assert scaled_dims(stroke.P, floor) == scaled
    u = stroke.t_s / stroke.tau_s
    assert np.max(np.abs(stroke.P[:, 1] - (-A / 2 + A * min_jerk(u)))) <= 3.8e-4  # 0.25 mm
    W = fit_forcing(stroke.t_s, stroke.P, CFG, scaled, window_s=0.2)
    R, _ = play(W, scaled, stroke.P[0], stroke.P[-1], tau=stroke.tau_s)
    u = np.arange(1, R.shape[0] + 1) * DT / stroke.tau_s
    assert np.max(np.abs(R[:, 1] - (-A / 2 + A * min_jerk(u)))) / A <= 1.9e-3  # 0.13%
    assert np.max(np.abs(R[:, 2] - (-5.0 - 1.5 * np.sin(np.pi * u) ** 2))) <= 0.088  # 59 mN
    assert np.max(np.abs(R[:, 0] - 0.4)) <= 1.2e-4  # 78 µm


def test_a_demonstration_without_two_strokes_is_refused():
    t = stroke_t()
    with pytest.raises(ValueError, match="at least two strokes"):
        split_strokes(t, min_jerk(t / TAU) * A, v_min=0.005)


@pytest.mark.parametrize(
    "field, value",
    [
        ("alpha_z", 0.0),
        ("alpha_z", math.nan),
        ("n_basis", 1),
        ("overlap", 1.0),
        ("alpha_x", -1.0),
        ("x_end", 0.0),
        ("t_end_ratio", 0.9),
    ],
)
def test_bad_config_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        DMPConfig(**{field: value})


def test_bad_dmp_inputs_are_refused():
    with pytest.raises(ValueError, match="weights must be finite"):
        DiscreteDMP(CFG, np.zeros((2, 10)), (True, True))
    with pytest.raises(ValueError, match="scaled must be 2 booleans"):
        DiscreteDMP(CFG, np.zeros((2, CFG.n_basis)), (True,))
    dmp = DiscreteDMP(CFG, np.zeros((2, CFG.n_basis)), (True, False))
    with pytest.raises(RuntimeError, match="before reset"):
        dmp.step(DT)
    with pytest.raises(ValueError, match="tau_s"):
        dmp.reset([0, 0], [0, 0], [1, 1], 0.0)
    with pytest.raises(ValueError, match="goal must be 2 finite"):
        dmp.reset([0, 0], [0, 0], [1, math.inf], 1.0)
