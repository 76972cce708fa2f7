"""LWPR over the DMP phase (the model of P2's H, P2 (10)-(11)): the RLS against batch weighted
least squares, a streaming fit, locality, the analytic derivatives and the skill-file state."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from student_station.correction import ALPHA_X, LWPR1D, LWPRConfig, phase_fields

NOISE = 0.3


def target(x):
    """A smooth 3-unit correction over the phase."""
    return 3.0 * np.sin(np.pi * x)


def dmp_phase(n: int) -> np.ndarray:
    """n phases as a DMP's canonical system P2 (9) visits them: x = exp(−α_x t/τ), t ∈ [0, τ]."""
    return np.exp(-ALPHA_X * np.arange(n) / (n - 1))


def stream(model: LWPR1D, xs: np.ndarray, ys: np.ndarray) -> None:
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        model.update(x, y)


def noisy_pass(seed: int = 0, n: int = 8000, cfg: LWPRConfig | None = None):
    rng = np.random.default_rng(seed)
    xs = dmp_phase(n)
    ys = target(xs) + NOISE * rng.standard_normal(n)
    model = LWPR1D.on_phase(cfg)
    stream(model, xs, ys)
    return model, xs, ys


def batch_wls(model: LWPR1D, k: int, xs, ys, prior: bool) -> np.ndarray:
    """[β₀, β₁] of RF k by batch weighted least squares over the samples it took, with or
    without the RLS's prior P₀ = p_init·diag(1, h_k) as a ridge P₀⁻¹."""
    d = xs - model.c[k]
    w = np.exp(-model.h[k] * d * d)
    took = w > model.cfg.w_prune
    z = np.stack([np.ones(took.sum()), d[took]], axis=1)
    a = z.T @ (w[took, None] * z)
    if prior:
        a += np.diag([1.0, 1.0 / model.h[k]]) / model.cfg.p_init
    return np.linalg.solve(a, z.T @ (w[took] * ys[took]))


def test_phase_fields_are_the_dmp_basis():
    """c_k = exp(−α_x k/(K−1)) from 1 to 0.01, each RF at ``overlap`` on its neighbour's centre."""
    c, h = phase_fields(50)
    assert c[0] == 1.0 and c[-1] == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_allclose(np.exp(-h[:-1] * np.diff(c) ** 2), 0.5, rtol=1e-12)


def test_rls_without_forgetting_is_batch_weighted_least_squares():
    """λ = 1: each RF's β is the batch WLS of the samples it took, exactly with the RLS's prior
    as a ridge (measured 1.9e-11 relative) and to the prior's weight without it (8.4e-8)."""
    cfg = LWPRConfig(lambda_init=1.0, lambda_final=1.0)
    rng = np.random.default_rng(1)
    xs = np.exp(-ALPHA_X * rng.uniform(0.0, 1.0, 3000))
    ys = target(xs) + NOISE * rng.standard_normal(xs.size)
    model = LWPR1D.on_phase(cfg)
    stream(model, xs, ys)
    with_prior = without = 0.0
    for k in range(model.n_fields):
        scale = np.maximum(1.0, np.abs(model.beta[k]))
        b = batch_wls(model, k, xs, ys, prior=True)
        with_prior = max(with_prior, float(np.max(np.abs(model.beta[k] - b) / scale)))
        b = batch_wls(model, k, xs, ys, prior=False)
        without = max(without, float(np.max(np.abs(model.beta[k] - b) / scale)))
    assert with_prior <= 1e-10
    assert without <= 2e-7


def test_one_streaming_pass_fits_a_smooth_target():
    """8000 noisy samples (σ = 0.3) in the DMP's phase order: RMSE over the phase as the DMP
    visits it measured 0.0165 (uniform in x 0.0182)."""
    model, _, _ = noisy_pass()
    x = dmp_phase(4001)
    rmse = math.sqrt(np.mean((np.array([model.predict(v) for v in x]) - target(x)) ** 2))
    assert rmse <= 0.033
    x = np.linspace(0.01, 1.0, 4001)
    rmse = math.sqrt(np.mean((np.array([model.predict(v) for v in x]) - target(x)) ** 2))
    assert rmse <= 0.036


def test_bookkeeping_counts_weights_and_estimates_the_noise():
    """n_seen = Σ w of the samples an RF took; the running weighted MSE of the a-priori
    residuals estimates the noise variance 0.09 (measured mean 0.092 over the RFs)."""
    model, xs, _ = noisy_pass()
    for k in (0, 20, 49):
        w = np.exp(-model.h[k] * (xs - model.c[k]) ** 2)
        assert model.n_seen[k] == pytest.approx(w[w > model.cfg.w_prune].sum(), rel=1e-12)
    assert 0.08 <= float(np.mean(model.mse)) <= 0.105
    assert np.all(model.mse[[0, 25, 49]] > 0.06)


def test_forgetting_anneals_per_receptive_field():
    """λ ← τ_λ λ + (1 − τ_λ) λ_final on each update an RF takes: after n updates
    λ = λ_f − (λ_f − λ_0) τ_λⁿ."""
    cfg = LWPRConfig()
    model = LWPR1D.on_phase(cfg)
    for _ in range(120):
        model.update(0.5, 1.0)
    k = int(np.argmin(np.abs(model.c - 0.5)))
    expected = cfg.lambda_final - (cfg.lambda_final - cfg.lambda_init) * cfg.tau_lambda**120
    assert model.lam[k] == pytest.approx(expected, rel=1e-14)
    far = int(np.argmin(np.abs(model.c - 0.02)))
    assert model.lam[far] == cfg.lambda_init


def test_fields_far_from_the_data_are_unchanged_and_predict_zero():
    """Data on x ∈ [0.5, 1] only: every RF more than 4 widths (σ_k = 1/√(2h_k)) from it keeps
    its initial β, P, λ and counters bit for bit, and the prediction is 0 well away from the
    data (x ≤ 0.15: measured ≤ 5e-17; it falls off over a few widths from the data's edge)."""
    rng = np.random.default_rng(2)
    xs = rng.uniform(0.5, 1.0, 2000)
    model = LWPR1D.on_phase()
    fresh = LWPR1D.on_phase()
    stream(model, xs, target(xs) + NOISE * rng.standard_normal(xs.size))
    sigma = 1.0 / np.sqrt(2.0 * model.h)
    far = model.c < 0.5 - 4.0 * sigma
    assert far.sum() >= 30
    for name in ("beta", "P", "lam", "stats"):
        assert np.array_equal(getattr(model, name)[far], getattr(fresh, name)[far])
        assert not np.array_equal(getattr(model, name)[~far], getattr(fresh, name)[~far])
    assert all(abs(model.predict(x)) <= 1e-12 for x in np.linspace(0.01, 0.15, 50))
    assert LWPR1D.on_phase().predict(0.4) == 0.0


def test_analytic_derivatives_equal_finite_differences():
    """(ŷ', ŷ'') against central differences of ``predict`` with step 1e-4·x over the visited
    phase, relative to |ŷ'| + 1/x and |ŷ''| + 1/x²: measured 8.9e-8 and 7.4e-7."""
    model, _, _ = noisy_pass()
    err1 = err2 = 0.0
    for x in dmp_phase(201):
        step = 1e-4 * x
        y, d1, d2 = model.predict_with_derivatives(x)
        assert y == model.predict(x)
        plus, minus = model.predict(x + step), model.predict(x - step)
        err1 = max(err1, abs((plus - minus) / (2 * step) - d1) / (abs(d1) + 1 / x))
        err2 = max(err2, abs((plus - 2 * y + minus) / step**2 - d2) / (abs(d2) + 1 / x**2))
    assert err1 <= 2e-7
    assert err2 <= 1.5e-6


def test_state_round_trips_bit_exact_through_msgpack():
    """state() → msgpack → from_state(): every array equal bit for bit, and the two models stay
    identical while both keep learning."""
    model, _, _ = noisy_pass(n=2000)
    back = LWPR1D.from_state(msgpack.unpackb(msgpack.packb(model.state())))
    assert back.cfg == model.cfg
    for name in ("c", "h", "beta", "P", "lam", "stats"):
        assert getattr(back, name).tobytes() == getattr(model, name).tobytes()
    rng = np.random.default_rng(3)
    for x, y in zip(rng.uniform(0.01, 1.0, 200), rng.standard_normal(200), strict=True):
        assert model.update(float(x), float(y)) == back.update(float(x), float(y))
    assert back.beta.tobytes() == model.beta.tobytes()
    assert all(back.predict(x) == model.predict(x) for x in dmp_phase(50))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda s: s.update(version=9), "version"),
        (lambda s: s.update(beta=s["beta"][:-1]), "beta"),
        (lambda s: s.update(P=[[float("nan")] * 3] * len(s["P"])), "P"),
        (lambda s: s.pop("stats"), "stats"),
        (lambda s: s["config"].update(p_init=-1.0), "p_init"),
    ],
)
def test_malformed_state_is_refused(mutate, message):
    state = LWPR1D.on_phase().state()
    mutate(state)
    with pytest.raises(ValueError, match=message):
        LWPR1D.from_state(state)


def test_bad_samples_and_fields_are_refused():
    model = LWPR1D.on_phase()
    with pytest.raises(ValueError, match="finite"):
        model.update(0.5, float("nan"))
    assert model.n_seen.sum() == 0.0
    with pytest.raises(ValueError, match="widths"):
        LWPR1D(np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="widths"):
        LWPR1D(np.ones(3), np.array([1.0, 0.0, 1.0]))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("w_prune", 0.0),
        ("w_prune", 1.0),
        ("lambda_init", 0.5),
        ("lambda_final", 1.01),
        ("tau_lambda", -0.1),
        ("p_init", float("inf")),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LWPRConfig(**{field: value})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"n_fields": 1}, "n_fields"), ({"alpha_x": 0.0}, "alpha_x"), ({"overlap": 1.0}, "overlap")],
)
def test_bad_phase_fields_name_the_argument(kwargs, field):
    with pytest.raises(ValueError, match=field):
        phase_fields(**kwargs)
