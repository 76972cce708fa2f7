"""The controller transition of P2 (20): β(t) and the blend, and the ablation on the 1-DoF
contact (``tests/rolling_plant.py``): from an impedance pressing 5 mm into a 20 kN/m spring to
the hybrid force controller at f_d = −5 N, blended over T = 0.25 s or switched at once."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from student_station.hybrid import HybridConfig, HybridForcePosition, SelectionConfig
from student_station.kalman import ForceKalman, ForceKalmanConfig
from student_station.transition import ControllerTransition, TransitionConfig
from tests.rolling_plant import DT, PointMass, Spring

T_SWITCH_S = 1.0  # the impedance settles on the contact first


def test_beta_is_t_over_t_inside_the_window_and_clipped_outside():
    tr = ControllerTransition(TransitionConfig(t_s=0.25))
    tr.start(3.0)
    t = 3.0 + np.linspace(0.0, 0.25, 1001)
    np.testing.assert_allclose([tr.beta(x) for x in t], (t - 3.0) / 0.25, rtol=0, atol=1e-12)
    assert tr.beta(2.0) == 0.0 and tr.beta(3.5) == 1.0
    assert not tr.done(3.2499) and tr.done(3.25)


def test_the_blend_is_the_convex_combination_of_the_commands():
    """P2 (20): u₁ at β = 0, u₂ at β = 1, (u₁ + u₂)/2 halfway; into ``out`` if given."""
    tr = ControllerTransition(TransitionConfig(t_s=0.5))
    tr.start(0.0)
    u1, u2 = np.array([1.0, -2.0, 3.0]), np.array([-4.0, 0.5, 9.0])
    np.testing.assert_array_equal(tr.blend(u1, u2, 0.0), u1)
    np.testing.assert_array_equal(tr.blend(u1, u2, 0.5), u2)
    out = np.empty(3)
    assert tr.blend(u1, u2, 0.25, out=out) is out
    np.testing.assert_allclose(out, 0.5 * (u1 + u2), atol=1e-15)


def test_a_zero_window_switches_at_the_start_time():
    tr = ControllerTransition(TransitionConfig(t_s=0.0))
    tr.start(1.0)
    assert tr.beta(1.0 - 1e-9) == 0.0 and tr.beta(1.0) == 1.0 and tr.done(1.0)


def test_beta_before_start_is_refused():
    with pytest.raises(ValueError, match="start"):
        ControllerTransition(TransitionConfig()).beta(0.0)


@pytest.mark.parametrize("value", [-0.1, float("inf"), 11.0])
def test_bad_window_names_the_field(value):
    with pytest.raises(ValueError, match="t_s"):
        TransitionConfig(t_s=value)


class Switch(NamedTuple):
    """The largest per-tick change of the z command from the switch on (N), the force before
    the switch and the force's extremes after it (N)."""

    step_n: float
    f_before_n: float
    f_max_n: float
    f_end_n: float


def switch(t_s: float, integrate_at_beta: bool = True, seconds: float = 3.0) -> Switch:
    """Impedance (all axes position, x_d,z 5 mm into the spring) until T_SWITCH_S, then the
    P2 (20) transition to the hybrid controller pressing with −5 N; the force through the
    filter, 0.4 N noise. The hybrid PI integrates at the rate β during the window (or at 1)."""
    plant = PointMass(Spring(), np.array([0.4, 0.0, -0.0045]))
    kf = ForceKalman(ForceKalmanConfig())
    kf.reset(plant.force())
    impedance = HybridForcePosition(HybridConfig(selection=SelectionConfig((True,) * 3)))
    hybrid = HybridForcePosition(HybridConfig())
    tr = ControllerTransition(TransitionConfig(t_s=t_s))
    x_d, zero, f_d = np.array([0.4, 0.0, -0.005]), np.zeros(3), np.array([0.0, 0.0, -5.0])
    n, k0 = round(seconds / DT), round(T_SWITCH_S / DT)
    u_z, f_z = np.empty(n), np.empty(n)
    for k in range(n):
        t = k * DT
        f = kf.step(plant.measure(), DT)
        u = impedance.step(plant.x, plant.xd, x_d, zero, zero, f, DT)
        if k == k0:
            tr.start(t)
        if k >= k0:
            integrate = tr.beta(t) if integrate_at_beta else 1.0
            u2 = hybrid.step(plant.x, plant.xd, x_d, zero, f_d, f, DT, integrate=integrate)
            u = tr.blend(u, u2, t)
        u_z[k] = u[2]
        plant.step(u)
        f_z[k] = plant.force()[2]
    step = float(np.abs(np.diff(u_z[k0 - 1 :])).max())
    return Switch(step, float(f_z[k0 - 1]), float(f_z[k0:].max()), float(f_z[-500:].mean()))


def test_the_window_spreads_the_command_step_and_bounds_the_overshoot():
    """Pressing with 9.1 N before the switch: at once, the command jumps 6.1 N in one tick
    and the force overshoots −5 N by 1.9 N; over 0.25 s the command moves ≤ 0.05 N a tick
    (≥ 5× less; ≤ 1 N) and overshoots by 0.85 N (≤ 1.5 N); both end at −5 N."""
    instant, blended = switch(0.0), switch(0.25)
    assert instant.f_before_n == pytest.approx(-9.09, abs=0.05)
    assert instant.step_n >= 4.0  # measured 6.1 N
    assert blended.step_n <= 0.08  # measured 0.050 N
    assert instant.step_n >= 5.0 * blended.step_n
    assert blended.f_max_n - (-5.0) <= 1.2  # measured 0.85 N
    assert instant.f_max_n - (-5.0) >= 1.5  # measured 1.9 N
    for run in (instant, blended):
        assert run.f_end_n == pytest.approx(-5.0, abs=0.05)


def test_integrating_at_the_rate_beta_keeps_the_pi_from_winding_up_in_the_window():
    """Through the window the impedance's share still presses harder than f_d: a PI
    integrating at full rate winds up and overshoots by 1.7 N, at the rate β by 0.85 N."""
    full = switch(0.25, integrate_at_beta=False)
    assert full.f_max_n - (-5.0) >= 1.4  # measured 1.68 N
    assert switch(0.25).f_max_n < full.f_max_n - 0.5
