"""P2's human correction: the interaction term H of the DMP and its γ gate (P2 (10)-(11)), the
correction dynamics and shared control (P2 (21)-(22)), and the operator's correction absorbed
pass after pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from student_station.correction import (
    ALPHA_X,
    CorrectionDynamics,
    CorrectionDynamicsConfig,
    HumanCoupling,
    SharedControl,
    SharedControlConfig,
)
from student_station.correction.shared import transition_matrix

AZ = 25.0  # α_z of the DMP
BZ = AZ / 4.0  # β_z, P2: α_z = 4β_z
DT = 0.001
STROKE_S = 4.0  # τ_s of a stroke: 0.2 m at 5 cm/s


def no_forcing(x: float) -> float:
    return 0.0


def forcing(x: float) -> float:
    """A non-zero F(x) (vanishing with x like P2 (7)'s)."""
    return 40.0 * x * math.sin(6.0 * x)


def trained(delta, noise: float, seed: int = 0, n: int = 8000) -> HumanCoupling:
    """A coupling whose LWPR took one pass of Δ(x) + noise in the DMP's phase order."""
    rng = np.random.default_rng(seed)
    coupling = HumanCoupling()
    for x in np.exp(-ALPHA_X * np.arange(n) / (n - 1)).tolist():
        coupling.model.update(x, float(delta(x)) + noise * float(rng.standard_normal()))
    return coupling


def bump(x: float) -> float:
    """3-unit correction in mid-stroke, vanishing (value and slope) at the start x = 1."""
    return 3.0 * math.exp(-(((x - 0.3) / 0.12) ** 2))


def start_offset(coupling: HumanCoupling, tau: float) -> tuple[float, float]:
    """(Δ̂, τΔ̇) at x = 1: the state offset for which the output is nominal + Δ̂ from t = 0."""
    _, d1, _ = coupling.model.predict_with_derivatives(1.0)
    return coupling.delta(1.0), tau * d1 * (-ALPHA_X / tau)


def euler_pair(coupling, tau, dt, f, offset, gamma=1, baked=False):
    """τ v̇ = α_z(β_z(g − p) − v) + F + H, τ ṗ = v by semi-implicit Euler, beside the same
    system without H (g = p₀ = −5); returns the phase and both outputs per tick."""
    n = int(round(1.2 * tau / dt))
    p = np.array([-5.0, -5.0 + offset[0]])
    v = np.array([0.0, offset[1]])
    x = 1.0
    out = np.empty((n, 3))
    for i in range(n):
        h = coupling.term(x, tau, ALPHA_X, AZ, BZ, gamma, baked)
        v = v + dt * (AZ * (BZ * (-5.0 - p) - v) + f(x) + np.array([0.0, h])) / tau
        p = p + dt * v / tau
        x -= dt * ALPHA_X * x / tau
        out[i] = x, p[0], p[1]
    return out


def rk4_pair(coupling, tau, dt, f, offset):
    """The same pair by classical RK4, the phase exact at the sub-steps."""

    def rate(s, x):
        h = coupling.h(x, tau, ALPHA_X, AZ, BZ)
        acc = (AZ * (BZ * (-5.0 - s[:2]) - s[2:]) + f(x) + np.array([0.0, h])) / tau
        return np.concatenate([s[2:] / tau, acc])

    n = int(round(1.2 * tau / dt))
    s = np.array([-5.0, -5.0 + offset[0], 0.0, offset[1]])
    x = 1.0
    half, full = math.exp(-ALPHA_X * dt / (2 * tau)), math.exp(-ALPHA_X * dt / tau)
    out = np.empty((n, 3))
    for i in range(n):
        k1 = rate(s, x)
        k2 = rate(s + dt / 2 * k1, x * half)
        k3 = rate(s + dt / 2 * k2, x * half)
        k4 = rate(s + dt * k3, x * full)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x *= full
        out[i] = x, s[0], s[1]
    return out


def identity_error(coupling, run) -> float:
    """max |p_H − p_nominal − Δ̂(x)| over the run, relative to Δ̂'s amplitude."""
    delta = np.array([coupling.delta(x) for x in run[:, 0]])
    return float(np.max(np.abs(run[:, 2] - run[:, 1] - delta)) / np.max(np.abs(delta)))


# -- (10): H = τ²Δ̈ + α_zτΔ̇ + α_zβ_zΔ -----------------------------------------------------------
@pytest.mark.parametrize("f", [no_forcing, forcing])
def test_h_makes_the_dmp_output_nominal_plus_delta(f):
    """Integrated accurately (RK4, 1 ms, τ = 1 s), the DMP with H is the nominal one plus
    Δ̂(x(t)) over the whole phase, for a Δ̂ learnt from noisy samples (σ = 0.3) whose value and
    slope at x = 1 give the start offset: measured 5.1e-10 of Δ̂'s amplitude (0.40 from the
    nominal's start instead)."""
    coupling = trained(lambda x: 3.0 * math.sin(math.pi * x), noise=0.3)
    run = rk4_pair(coupling, 1.0, DT, f, start_offset(coupling, 1.0))
    assert identity_error(coupling, run) <= 1e-9


@pytest.mark.parametrize("f", [no_forcing, forcing])
def test_h_at_the_dmps_own_step_from_the_same_start(f):
    """With the DMP's semi-implicit Euler at 1 ms over a stroke (τ = 4 s), both systems started
    from the same state (Δ̂ and its slope ≈ 0 at x = 1): the outputs differ by Δ̂ to 8.6e-4 of
    its amplitude (the integrator's first-order error: 4.3e-4 at 0.5 ms)."""
    coupling = trained(bump, noise=0.0)
    assert abs(coupling.delta(1.0)) < 1e-5
    coarse = identity_error(coupling, euler_pair(coupling, STROKE_S, DT, f, (0.0, 0.0)))
    fine = identity_error(coupling, euler_pair(coupling, STROKE_S, DT / 2, f, (0.0, 0.0)))
    assert coarse <= 1.7e-3
    assert 1.8 <= coarse / fine <= 2.2


# -- (11): the γ gate ----------------------------------------------------------------------------
def test_autonomous_mode_leaves_the_skill_bit_identical():
    """γ = 0 without H baked: the term is exactly +0.0 and the DMP's output equals the nominal
    one bit for bit over the stroke."""
    coupling = trained(bump, noise=0.3)
    assert coupling.h(0.3, STROKE_S, ALPHA_X, AZ, BZ) != 0.0
    term = coupling.term(0.3, STROKE_S, ALPHA_X, AZ, BZ, 0, False)
    assert term == 0.0 and math.copysign(1.0, term) == 1.0
    run = euler_pair(coupling, STROKE_S, DT, forcing, (0.0, 0.0), gamma=0)
    assert np.array_equal(run[:, 1], run[:, 2])


def test_training_only_while_the_operator_corrects():
    """γ = 0: ``train`` leaves the model bit-identical; γ = 1: it learns Δ = f_measured −
    f_nominal, exactly as the model fed with the differences."""
    coupling = trained(bump, noise=0.3)
    before = coupling.model.state()
    rng = np.random.default_rng(4)
    samples = [
        (float(x), float(f), -5.0)
        for x, f in zip(rng.uniform(0.01, 1, 300), rng.normal(-3, 1, 300), strict=True)
    ]
    assert all(coupling.train(x, f, fn, 0) == 0 for x, f, fn in samples)
    assert coupling.model.state() == before
    direct = trained(bump, noise=0.3)
    for x, f, fn in samples:
        assert coupling.train(x, f, fn, 1) == direct.model.update(x, HumanCoupling.target(f, fn))
    assert coupling.model.beta.tobytes() == direct.model.beta.tobytes()
    assert coupling.model.state() != before


def test_a_baked_skill_applies_h_in_autonomous_mode():
    coupling = trained(bump, noise=0.3)
    for x in (0.9, 0.3, 0.05):
        h = coupling.h(x, STROKE_S, ALPHA_X, AZ, BZ)
        assert h != 0.0
        assert coupling.term(x, STROKE_S, ALPHA_X, AZ, BZ, 0, True) == h
        assert coupling.term(x, STROKE_S, ALPHA_X, AZ, BZ, 1, False) == h
        assert coupling.delta(x) == coupling.model.predict(x)
    run = euler_pair(coupling, STROKE_S, DT, forcing, (0.0, 0.0), gamma=0, baked=True)
    assert np.max(np.abs(run[:, 2] - run[:, 1])) > 2.5


def test_bad_gate_and_time_scale_are_refused():
    coupling = HumanCoupling()
    with pytest.raises(ValueError, match="gamma"):
        coupling.term(0.5, 1.0, ALPHA_X, AZ, BZ, 2, False)
    with pytest.raises(ValueError, match="gamma"):
        coupling.train(0.5, 1.0, 0.0, -1)
    with pytest.raises(ValueError, match="tau_s"):
        coupling.h(0.5, 0.0, ALPHA_X, AZ, BZ)


# -- (22): the correction dynamics ---------------------------------------------------------------
def test_step_response_is_critically_damped():
    """A step u = 2 reaches 2 without overshoot, on the exact response
    2(1 − (1 + ωt)e^{−ωt}) (ω = 10 rad/s) at every tick; 90% at 0.389 s (3.890/ω)."""
    dyn = CorrectionDynamics(n=1)
    t = DT * np.arange(1, 3001)
    y = np.array([dyn.step(np.array([2.0]), DT)[0] for _ in t])
    np.testing.assert_allclose(y, 2.0 * (1.0 - (1.0 + 10.0 * t) * np.exp(-10.0 * t)), atol=1e-12)
    assert np.all(np.diff(y) >= 0.0) and y.max() <= 2.0
    assert t[np.argmax(y >= 1.8)] == pytest.approx(0.389, abs=1.5e-3)
    under = CorrectionDynamics(CorrectionDynamicsConfig(b_c=4.0), n=1)
    assert max(under.step(np.array([2.0]), DT)[0] for _ in t) > 2.5


def test_the_step_is_exact_for_any_dt():
    """One 50 ms step equals fifty 1 ms steps (u held), and Φ equals a series exp(A dt)
    for under-, critically and over-damped dynamics."""
    a, b = CorrectionDynamics(n=1), CorrectionDynamics(n=1)
    for _ in range(50):
        a.step(np.array([1.0]), DT)
    b.step(np.array([1.0]), 0.05)
    assert a.delta_y[0] == pytest.approx(b.delta_y[0], abs=1e-14)
    assert a.delta_yd[0] == pytest.approx(b.delta_yd[0], abs=1e-12)
    for k, c in ((100.0, 4.0), (100.0, 20.0), (100.0, 60.0)):
        m = np.array([[0.0, 1.0], [-k, -c]]) * (0.02 / 64)
        phi, term = np.eye(2), np.eye(2)
        for j in range(1, 20):
            term = term @ m / j
            phi = phi + term
        phi = np.linalg.matrix_power(phi, 64)
        np.testing.assert_allclose(transition_matrix(k, c, 0.02), phi.ravel(), atol=1e-13)


def test_shared_control_corrects_one_dof_and_returns_without_a_jump():
    """(21) with the z force selected: x and y stay the nominal bit for bit whatever u says;
    while γ = 1 z settles at x_n + u; when γ drops δy returns to 0 through (22) with no jump
    (≤ 2·ω/e·dt per tick), down to 2e-5 after 1.5 s (2·16e⁻¹⁵ ≈ 1e-5 from rest)."""
    shared = SharedControl()
    u = np.array([5.0, -5.0, 2.0])
    rows = []
    for i in range(3000):
        x_n = np.array([0.5, 0.1 * i * DT, -5.0])
        gamma = 1 if i < 1500 else 0
        rows.append((x_n, shared.step(x_n, u, gamma, DT).copy()))
    x_n = np.array([r[0] for r in rows])
    x = np.array([r[1] for r in rows])
    assert np.array_equal(x[:, :2], x_n[:, :2])
    assert x[1499, 2] == pytest.approx(-5.0 + 2.0 * (1.0 - 16.0 * math.exp(-15.0)), abs=1e-12)
    dz = np.diff(x[:, 2])
    assert np.max(np.abs(dz)) <= 2.0 * 10.0 / math.e * DT * 1.001
    assert np.all(dz[1499:] <= 0.0)
    assert abs(shared.delta_y[2]) <= 2e-5 and x[-1, 2] - x_n[-1, 2] > 0.0
    shared.reset()
    assert np.array_equal(shared.step(x_n[0], u, 0, DT), x_n[0])


@pytest.mark.parametrize(("field", "value"), [("k_c", 0.0), ("k_c", float("nan")), ("b_c", -1.0)])
def test_bad_dynamics_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        CorrectionDynamicsConfig(**{field: value})


def test_bad_shared_input_is_refused():
    with pytest.raises(ValueError, match="axes"):
        SharedControlConfig(axes=(True, False))
    shared = SharedControl()
    with pytest.raises(ValueError, match="gamma"):
        shared.step(np.zeros(3), np.zeros(3), 2, DT)
    with pytest.raises(ValueError, match="dt"):
        shared.step(np.zeros(3), np.zeros(3), 1, 0.0)
    with pytest.raises(ValueError, match="u must have shape"):
        shared.step(np.zeros(3), np.zeros(2), 1, DT)


# -- the whole idea: the operator's correction absorbed pass after pass --------------------------
def wanted(x: float) -> float:
    """The force the operator wants on this dough: 2.5 N lighter than the nominal −5 N in
    mid-stroke."""
    return -5.0 + 2.5 * math.sin(math.pi * x) ** 2


def operator_pass(coupling, dynamics, rng) -> float:
    """One stroke in shared control (γ = 1): the operator supplies u = wanted − (nominal + Δ̂),
    δy follows through (22), the measured force (nominal + Δ̂ + δy, 0.09 N of filtered noise)
    trains H at 250 Hz. Returns the operator's mean |u| (N)."""
    n, tau = int(STROKE_S / DT), STROKE_S
    p_n, v_n = -5.0, 0.0
    p_h, v_h = -5.0 + start_offset(coupling, tau)[0], start_offset(coupling, tau)[1]
    dynamics.reset()
    u, total, x = np.zeros(1), 0.0, 1.0
    for i in range(n):
        h = coupling.term(x, tau, ALPHA_X, AZ, BZ, 1, False)
        u[0] = wanted(x) - p_h
        total += abs(u[0])
        delta_y = dynamics.step(u, DT)[0]
        if i % 4 == 0:
            coupling.train(x, p_h + delta_y + 0.09 * float(rng.standard_normal()), p_n, 1)
        v_n += DT * AZ * (BZ * (-5.0 - p_n) - v_n) / tau
        p_n += DT * v_n / tau
        v_h += DT * (AZ * (BZ * (-5.0 - p_h) - v_h) + h) / tau
        p_h += DT * v_h / tau
        x -= DT * ALPHA_X * x / tau
    return total / n


def test_the_operator_corrects_less_pass_after_pass():
    """Five passes: the operator's mean |u| falls every pass, measured 0.264 → 0.173 → 0.139 →
    0.129 → 0.115 N (pass 5 / pass 1 = 0.44; the lag of (22) against the phase's fast start
    sets the rate: with δy = u it is 0.14 → 0.025 in two passes)."""
    rng = np.random.default_rng(0)
    coupling, dynamics = HumanCoupling(), CorrectionDynamics(n=1)
    means = [operator_pass(coupling, dynamics, rng) for _ in range(5)]
    assert all(b < a for a, b in zip(means, means[1:], strict=False))
    assert 0.2 <= means[0] <= 0.33
    assert means[-1] / means[0] <= 0.5
