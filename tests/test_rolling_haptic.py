"""The teacher robot as P2's haptic device: the rendering P2 (5), its force bound, and the
device output of shared control."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teacher_station.rolling.haptic import DeviceOutput, HapticConfig, render_feedback

HAPTIC = HapticConfig()


def test_render_feedback_is_p2_5_with_k_m_scaling_both_terms():
    rng = np.random.default_rng(0)
    cfg = HapticConfig(k_m=0.7, d_m_n_s_m=12.0, f_max_n=200.0)
    for _ in range(20):
        f_e, xd = rng.uniform(-5.0, 5.0, 3), rng.uniform(-0.2, 0.2, 3)
        np.testing.assert_allclose(
            render_feedback(f_e, xd, cfg), 0.7 * (-f_e - 12.0 * xd), rtol=1e-14, atol=1e-14
        )
    out = np.zeros(3)  # a press and a resistance to +y rolling are felt as up and back
    render_feedback(np.array([0.0, 2.0, -5.0]), np.zeros(3), HAPTIC, out)
    np.testing.assert_array_equal(out, [0.0, -2.0, 5.0])


def test_render_force_limit_scales_the_norm_and_keeps_the_direction():
    cfg = HapticConfig(k_m=1.0, d_m_n_s_m=0.0, f_max_n=10.0)
    f_e = np.array([3.0, 24.0, -12.0])  # |f_e| = 27 N
    f_m = render_feedback(f_e, np.zeros(3), cfg)
    assert np.linalg.norm(f_m) == pytest.approx(10.0, rel=1e-14)
    np.testing.assert_allclose(f_m, -f_e * 10.0 / 27.0, rtol=1e-14)
    below = np.array([3.0, 6.0, -6.0])  # 9 N: untouched
    np.testing.assert_array_equal(render_feedback(below, np.zeros(3), cfg), -below)


def test_device_output_is_the_handle_displacement_on_the_selected_axis():
    dev = DeviceOutput((0.5, 0.0, 0.2), 200.0)
    np.testing.assert_allclose(dev.u(np.array([0.51, -0.02, 0.215])), [0.0, 0.0, 3.0], rtol=1e-12)
    assert dev.u(np.array([0.4, 0.1, 0.19]))[2] == pytest.approx(-2.0, rel=1e-12)
    xy = DeviceOutput((0.0, 0.0, 0.0), 100.0, (True, True, False))
    np.testing.assert_allclose(xy.u(np.array([0.01, 0.02, 0.5])), [1.0, 2.0, 0.0], rtol=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [("k_m", -0.1), ("k_m", math.nan), ("d_m_n_s_m", -1.0), ("f_max_n", 0.0), ("f_max_n", 201.0)],
)
def test_haptic_config_rejects(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be in .* got {value}"):
        HapticConfig(**{field: value})


BAD_DEVICE = [("grasp_m", (0.0, 0.0)), ("grasp_m", (0.0, math.inf, 0.0)), ("gain_n_m", 0.0)]


@pytest.mark.parametrize(("field", "value"), [*BAD_DEVICE, ("axes", (0, 0, 1))])
def test_device_output_rejects(field, value):
    args = {"grasp_m": (0.0, 0.0, 0.0), "gain_n_m": 200.0, field: value}
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        DeviceOutput(**args)
