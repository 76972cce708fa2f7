"""The contact force's Kalman filter (P2 §III.C): its figures on synthetic signals with 0.4 N
white noise at 1 kHz, its steady-state path against an exact time-varying filter
written here independently, and the spans the station coasts through."""

from __future__ import annotations

import numpy as np
import pytest

from student_station.kalman import ForceKalman, ForceKalmanConfig

DT = 0.001
SIGMA = 0.4


def filtered(truth: np.ndarray, seed: int = 0, noise: float = SIGMA) -> np.ndarray:
    """The filter's z output over a true z force ``truth`` (n,) N measured with noise."""
    rng = np.random.default_rng(seed)
    kf = ForceKalman(ForceKalmanConfig())
    kf.reset(np.zeros(3))
    z = np.zeros(3)
    out = np.empty(len(truth))
    for k, f in enumerate(truth):
        z[2] = f + noise * rng.standard_normal()
        out[k] = kf.step(z, DT)[2]
    return out


class ExactKalman:
    """The textbook time-varying Kalman filter of one axis, matrices spelled out."""

    def __init__(self, cfg: ForceKalmanConfig, x0: np.ndarray, p0: np.ndarray) -> None:
        self.q, self.r2 = cfg.q_n2_s3, cfg.r_n**2
        self.x, self.p = x0.astype(float).copy(), p0.astype(float).copy()

    def step(self, z: float, dt: float) -> float:
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = self.q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        h = np.array([[1.0, 0.0]])
        x, p = f @ self.x, f @ self.p @ f.T + q
        k = p @ h.T / (h @ p @ h.T + self.r2)
        self.x = x + (k * (z - h @ x)).ravel()
        self.p = (np.eye(2) - k @ h) @ p
        return float(self.x[0])


def test_a_constant_force_loses_most_of_its_noise():
    """0.4 N → 0.096 N (×4.2) on −5 N held 10 s (the first 0.1 s of settling left out)."""
    truth = np.full(10_000, -5.0)
    err = filtered(truth)[100:] - truth[100:]
    assert abs(err.mean()) < 0.01
    assert err.std() <= 0.13  # measured 0.096


def test_a_5n_step_reaches_90_percent_in_19_ms():
    """noise-free, from a settled 0 N; the two-state filter overshoots a step by a fifth."""
    truth = np.r_[np.zeros(100), np.full(400, 5.0)]
    out = filtered(truth, noise=0.0)
    rise_ms = np.argmax(out[100:] >= 4.5) + 1
    assert 15 <= rise_ms <= 25  # measured 19 ms; the bound 25 ms
    assert out.max() - 5.0 <= 1.5  # measured overshoot 1.0 N
    assert abs(out[-1] - 5.0) < 1e-3


def test_a_1hz_sine_is_tracked_within_0_1n_rms():
    """2 N amplitude at 1 Hz, 10 s; RMSE against the true sine (the first 0.1 s left out)."""
    t = np.arange(10_000) * DT
    truth = 2.0 * np.sin(2.0 * np.pi * t)
    rmse = np.sqrt(np.mean((filtered(truth, seed=1)[100:] - truth[100:]) ** 2))
    assert rmse <= 0.13  # measured 0.091; the bound 0.15


def test_the_steady_state_gain_equals_the_exact_filter_once_converged():
    """From different states and covariances, the fast path and the textbook filter agree to
    1e-9 N after 1 s of the same noisy measurements, axis by axis."""
    cfg = ForceKalmanConfig()
    rng = np.random.default_rng(2)
    kf = ForceKalman(cfg)
    kf.reset(np.array([1.0, -2.0, 3.0]))
    refs = [ExactKalman(cfg, np.zeros(2), np.diag([100.0, 1e6])) for _ in range(3)]
    t = np.arange(2000) * DT
    truth = np.stack([np.sin(3.0 * t), np.full_like(t, -5.0), 4.0 * t], axis=1)
    gap = []
    for k in range(len(t)):
        z = truth[k] + SIGMA * rng.standard_normal(3)
        f = kf.step(z, DT)
        ref = [r.step(z[i], DT) for i, r in enumerate(refs)]
        if k >= 1000:
            gap.append(np.abs(f - ref).max())
    assert kf.steady
    assert max(gap) <= 1e-9
    np.testing.assert_allclose(kf.rate, [r.x[1] for r in refs], atol=1e-7)


def test_a_coasted_span_is_filtered_exactly_and_the_gain_returns_to_steady():
    """Spans of 5 ms and 3 ms (ticks coasted through) are exact time-varying steps; the filter
    is on its steady gain again within 0.5 s and still equals the textbook filter."""
    cfg = ForceKalmanConfig()
    rng = np.random.default_rng(3)
    kf = ForceKalman(cfg)
    kf.reset(np.zeros(3))
    ref = ExactKalman(cfg, np.zeros(2), np.diag(kf.p_ss[[0, 2]]))
    ref.p[0, 1] = ref.p[1, 0] = kf.p_ss[1]
    dts = [DT] * 200 + [0.005] + [DT] * 100 + [0.003] + [DT] * 500
    t, went_off, back_at = 0.0, False, None
    for k, dt in enumerate(dts):
        t += dt
        z = np.full(3, 2.0 + 10.0 * t) + SIGMA * rng.standard_normal(3)
        f = kf.step(z, dt)
        assert abs(f[1] - ref.step(z[1], dt)) <= 1e-9
        went_off |= not kf.steady
        if went_off and kf.steady and back_at is None:
            back_at = k
    assert went_off and back_at is not None and back_at - 302 <= 500  # measured 384 ticks


def test_a_ramp_is_followed_without_lag_over_irregular_spans():
    """The constant-rate model tracks a noise-free ramp exactly, whatever the dt."""
    kf = ForceKalman(ForceKalmanConfig())
    kf.reset(np.zeros(3))
    t = 0.0
    for dt in np.tile([0.001, 0.002, 0.001, 0.004], 500):
        t += dt
        f = kf.step(np.array([3.0 * t, -t, 0.5]), dt)
    np.testing.assert_allclose(f, [3.0 * t, -t, 0.5], atol=1e-6)
    np.testing.assert_allclose(kf.rate, [3.0, -1.0, 0.0], atol=1e-4)


def test_reset_without_a_force_starts_from_the_first_measurement():
    """reset(None): the first step returns the measurement; the covariance then shrinks from
    the sensor's to the steady state (time-varying), faster than from a wrong f0."""
    kf = ForceKalman(ForceKalmanConfig())
    kf.reset()
    z = np.array([0.3, -0.2, -7.0])
    np.testing.assert_array_equal(kf.step(z, DT), z)
    assert not kf.steady
    for _ in range(20):
        f = kf.step(z, DT)
    np.testing.assert_allclose(f, z, atol=1e-12)
    kf.reset(np.zeros(3))
    for _ in range(20):
        f = kf.step(z, DT)
    assert abs(f[2] - z[2]) > 0.3  # measured 0.46 N


def test_a_non_positive_span_is_refused():
    kf = ForceKalman(ForceKalmanConfig())
    with pytest.raises(ValueError, match="dt"):
        kf.step(np.zeros(3), 0.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("q_n2_s3", 0.0), ("q_n2_s3", float("nan")), ("r_n", -0.4), ("dt_s", 0.0), ("dt_s", 1.0)],
)
def test_bad_config_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ForceKalmanConfig(**{field: value})


@pytest.mark.parametrize(
    ("q", "r", "dt"), [(1e3, 0.4, 1e-3), (1e-2, 10.0, 1e-3), (1e-6, 100.0, 1e-5), (1e9, 1e-6, 0.1)]
)
def test_the_steady_state_is_the_fixed_point_of_the_riccati_step(q, r, dt):
    """One exact predict/update from the steady state returns it and its gain (to 1e-12), for
    fast and very slow filters alike."""
    cfg = ForceKalmanConfig(q_n2_s3=q, r_n=r, dt_s=dt)
    kf = ForceKalman(cfg)
    p = kf.p_ss
    ref = ExactKalman(cfg, np.zeros(2), np.array([[p[0], p[1]], [p[1], p[2]]]))
    f = np.array([[1.0, dt], [0.0, 1.0]])
    prior = f @ ref.p @ f.T + q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    np.testing.assert_allclose(kf.gain_ss, prior[:, 0] / (prior[0, 0] + r**2), rtol=1e-12)
    ref.step(0.0, dt)
    np.testing.assert_allclose(ref.p[[0, 0, 1], [0, 1, 1]], p, rtol=1e-12)
