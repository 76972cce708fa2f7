"""Incremental locally weighted regression over the DMP phase x ∈ (0, 1] (LWPR, 1-D input).

The model of P2's human interaction term, P2 (10)-(11): K receptive fields (RFs) with centre c_k
and width h_k, activation w_k(x) = exp(−h_k (x − c_k)²), each holding a local linear model
m_k(x) = β₀ₖ + β₁ₖ (x − c_k). With one input, LWPR's PLS projection is the input itself, so
each RF is a weighted linear regression fitted by recursive least squares with forgetting.
The prediction is ŷ(x) = Σ w_k m_k / Σ w_k; an RF that never saw data holds β = 0, so ŷ is 0
where nobody trained. The RFs are fixed (the phase range is known): no RF is created or
pruned, and the widths are not adapted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.jit import kernel

# α_x = −ln 0.01: the canonical system P2 (9) reaches x = 0.01 at t = τ_s.
ALPHA_X = -math.log(0.01)
STATE_VERSION = 1
# Columns of LWPR1D.stats: n_seen = Σw, discounted Σw, discounted Σ w e² (a-priori residuals).
_N_SEEN, _SUM_W, _SUM_WE2 = 0, 1, 2


@dataclass(frozen=True)
class LWPRConfig:
    """Learning parameters of :class:`LWPR1D` (the RFs themselves come from ``phase_fields``)."""

    # An RF takes a sample only where its activation exceeds this (LWPR's w_prune).
    w_prune: float = 1e-3
    # Forgetting λ of each RF's RLS, annealed per update λ ← τ_λ λ + (1 − τ_λ) λ_final. At the
    # 250 Hz learning rate 0.9995 remembers ~2000 samples, about two strokes.
    lambda_init: float = 0.995
    lambda_final: float = 0.9995
    # Per RF update: λ is within 5% of λ_final's gap after ~300 updates, about one visit of the
    # phase through an RF at 250 Hz and τ_s = 4 s.
    tau_lambda: float = 0.99
    # Prior covariance of β: P₀ = p_init · diag(1, h_k), the slope's prior scaled by the RF's
    # own length 1/√h_k so that every RF gets the same weak prior (a ridge of 1/p_init in
    # units of the local model's output over the RF's width).
    p_init: float = 1e6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w_prune) and 0.0 < self.w_prune < 1.0):
            raise ValueError(f"w_prune must be in (0, 1), got {self.w_prune}")
        if not (math.isfinite(self.lambda_init) and 0.9 <= self.lambda_init <= 1.0):
            raise ValueError(f"lambda_init must be in [0.9, 1], got {self.lambda_init}")
        if not (math.isfinite(self.lambda_final) and 0.9 <= self.lambda_final <= 1.0):
            raise ValueError(f"lambda_final must be in [0.9, 1], got {self.lambda_final}")
        if not (math.isfinite(self.tau_lambda) and 0.0 <= self.tau_lambda <= 1.0):
            raise ValueError(f"tau_lambda must be in [0, 1], got {self.tau_lambda}")
        if not (math.isfinite(self.p_init) and 1e-3 <= self.p_init <= 1e12):
            raise ValueError(f"p_init must be in [1e-3, 1e12], got {self.p_init}")


def phase_fields(
    n_fields: int = 50, alpha_x: float = ALPHA_X, overlap: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Centres and widths on the phase like the DMP basis P2 (8): c_k = exp(−α_x k/(K−1)),
    h_k = −ln(overlap)/(c_{k+1} − c_k)² (an RF's activation is ``overlap`` at its neighbour's
    centre; the last RF takes its neighbour's width)."""
    if not (isinstance(n_fields, int) and 2 <= n_fields <= 1000):
        raise ValueError(f"n_fields must be an integer in [2, 1000], got {n_fields!r}")
    if not (math.isfinite(alpha_x) and 0.0 < alpha_x <= 20.0):
        raise ValueError(f"alpha_x must be in (0, 20], got {alpha_x}")
    if not (math.isfinite(overlap) and 0.0 < overlap < 1.0):
        raise ValueError(f"overlap must be in (0, 1), got {overlap}")
    centres = np.exp(-alpha_x * np.arange(n_fields) / (n_fields - 1))
    gaps = np.diff(centres)
    gaps = np.append(gaps, gaps[-1])
    return centres, -math.log(overlap) / gaps**2


class LWPR1D:
    """LWPR over a scalar input: ``update(x, y)`` one sample, ``predict(x)``, and the analytic
    first and second derivatives of the prediction."""

    def __init__(
        self, centres: np.ndarray, widths: np.ndarray, cfg: LWPRConfig | None = None
    ) -> None:
        self.cfg = cfg if cfg is not None else LWPRConfig()
        c = np.array(centres, dtype=np.float64).ravel()
        h = np.array(widths, dtype=np.float64).ravel()
        if c.size == 0 or c.shape != h.shape:
            raise ValueError(
                f"centres and widths must be non-empty and of one length, got {c.size}, {h.size}"
            )
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(h)) and np.all(h > 0.0)):
            raise ValueError("centres must be finite and widths finite and > 0")
        self.c = c  # c_k
        self.h = h  # h_k (1/input²)
        self.beta = np.zeros((c.size, 2))  # [β₀ₖ, β₁ₖ]
        self.P = np.zeros((c.size, 3))  # RLS covariance [P₀₀, P₀₁, P₁₁] (symmetric 2×2)
        self.P[:, 0] = self.cfg.p_init
        self.P[:, 2] = self.cfg.p_init * h
        self.lam = np.full(c.size, self.cfg.lambda_init, dtype=np.float64)  # λ of each RF
        self.stats = np.zeros((c.size, 3))  # n_seen, discounted Σw, discounted Σ w e²
        self._params = np.array([self.cfg.w_prune, self.cfg.lambda_final, self.cfg.tau_lambda])
        self._out = np.zeros(3)

    @classmethod
    def on_phase(cls, cfg: LWPRConfig | None = None, n_fields: int = 50) -> LWPR1D:
        """K = ``n_fields`` RFs placed like the DMP's basis (``phase_fields``)."""
        return cls(*phase_fields(n_fields), cfg)

    @property
    def n_fields(self) -> int:
        return self.c.size

    @property
    def n_seen(self) -> np.ndarray:
        """Σ w of the samples each RF took (K,)."""
        return self.stats[:, _N_SEEN]

    @property
    def mse(self) -> np.ndarray:
        """Each RF's weighted mean squared a-priori residual, discounted by its λ (K,); 0 for
        an RF that took no sample."""
        sum_w = self.stats[:, _SUM_W]
        return np.divide(self.stats[:, _SUM_WE2], sum_w, out=np.zeros_like(sum_w), where=sum_w > 0)

    def update(self, x: float, y: float) -> int:
        """Take one sample (phase ``x``, target ``y``) into every RF with w_k > w_prune; returns
        how many RFs took it."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"x and y must be finite, got {x}, {y}")
        return lwpr_update(
            x, y, self.c, self.h, self.beta, self.P, self.lam, self.stats, self._params
        )

    def predict(self, x: float) -> float:
        """ŷ(x) = Σ w_k m_k(x) / Σ w_k (0 where no RF is active)."""
        return lwpr_predict(x, self.c, self.h, self.beta)

    def predict_with_derivatives(self, x: float) -> tuple[float, float, float]:
        """(ŷ, dŷ/dx, d²ŷ/dx²) at ``x``, analytic."""
        out = self._out
        lwpr_derivatives(x, self.c, self.h, self.beta, out)
        return float(out[0]), float(out[1]), float(out[2])

    def state(self) -> dict:
        """The whole model as plain lists of float64 (a skill file's payload)."""
        return {
            "version": STATE_VERSION,
            "config": {
                "w_prune": self.cfg.w_prune,
                "lambda_init": self.cfg.lambda_init,
                "lambda_final": self.cfg.lambda_final,
                "tau_lambda": self.cfg.tau_lambda,
                "p_init": self.cfg.p_init,
            },
            "centres": self.c.tolist(),
            "widths": self.h.tolist(),
            "beta": self.beta.tolist(),
            "P": self.P.tolist(),
            "lam": self.lam.tolist(),
            "stats": self.stats.tolist(),
        }

    @classmethod
    def from_state(cls, state: dict) -> LWPR1D:
        """The model ``state()`` wrote, bit-exact; ValueError on a malformed state."""
        if state.get("version") != STATE_VERSION:
            raise ValueError(
                f"LWPR state version must be {STATE_VERSION}, got {state.get('version')!r}"
            )
        try:
            model = cls(state["centres"], state["widths"], LWPRConfig(**state["config"]))
            k = model.n_fields
            for name, attr, shape in (
                ("beta", "beta", (k, 2)),
                ("P", "P", (k, 3)),
                ("lam", "lam", (k,)),
                ("stats", "stats", (k, 3)),
            ):
                value = np.array(state[name], dtype=np.float64)
                if value.shape != shape or not np.all(np.isfinite(value)):
                    raise ValueError(f"LWPR state {name} must be finite of shape {shape}")
                getattr(model, attr)[...] = value
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed LWPR state: {exc!r}") from exc
        return model


@kernel("i8(f8, f8, f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1])")
def lwpr_update(x, y, c, h, beta, P, lam, stats, params):
    """Weighted RLS with forgetting in every RF with w > w_prune: z = [1, x − c],
    g = P z/(λ/w + zᵀPz), β += g (y − zᵀβ), P = (P − g zᵀP)/λ; then λ annealed."""
    w_prune, lam_final, tau_lam = params[0], params[1], params[2]
    taken = 0
    for k in range(c.shape[0]):
        d = x - c[k]
        w = math.exp(-h[k] * d * d)
        if w <= w_prune:
            continue
        lam_k = lam[k]
        p00, p01, p11 = P[k, 0], P[k, 1], P[k, 2]
        pz0 = p00 + p01 * d  # P z
        pz1 = p01 + p11 * d
        denom = lam_k / w + pz0 + d * pz1
        e = y - (beta[k, 0] + beta[k, 1] * d)
        beta[k, 0] += pz0 / denom * e
        beta[k, 1] += pz1 / denom * e
        P[k, 0] = (p00 - pz0 * pz0 / denom) / lam_k
        P[k, 1] = (p01 - pz0 * pz1 / denom) / lam_k
        P[k, 2] = (p11 - pz1 * pz1 / denom) / lam_k
        stats[k, 0] += w
        stats[k, 1] = lam_k * stats[k, 1] + w
        stats[k, 2] = lam_k * stats[k, 2] + w * e * e
        lam[k] = tau_lam * lam_k + (1.0 - tau_lam) * lam_final
        taken += 1
    return taken


@kernel("f8(f8, f8[::1], f8[::1], f8[:, ::1])")
def lwpr_predict(x, c, h, beta):
    """ŷ = Σ w_k m_k / Σ w_k over all RFs (0 if none is active)."""
    a = 0.0
    b = 0.0
    for k in range(c.shape[0]):
        d = x - c[k]
        w = math.exp(-h[k] * d * d)
        a += w * (beta[k, 0] + beta[k, 1] * d)
        b += w
    return a / b if b > 1e-300 else 0.0


@kernel("void(f8, f8[::1], f8[::1], f8[:, ::1], f8[::1])")
def lwpr_derivatives(x, c, h, beta, out):
    """out = (ŷ, ŷ', ŷ'') from A = Σ w m, B = Σ w and their derivatives in x:
    w' = −2h(x − c)w, w'' = (4h²(x − c)² − 2h)w, A' = Σ(w'm + wβ₁), A'' = Σ(w''m + 2w'β₁),
    ŷ' = (A' − ŷB')/B, ŷ'' = (A'' − 2ŷ'B' − ŷB'')/B."""
    a = a1 = a2 = b = b1 = b2 = 0.0
    for k in range(c.shape[0]):
        d = x - c[k]
        hk = h[k]
        w = math.exp(-hk * d * d)
        w1 = -2.0 * hk * d * w
        w2 = (4.0 * hk * hk * d * d - 2.0 * hk) * w
        m = beta[k, 0] + beta[k, 1] * d
        a += w * m
        a1 += w1 * m + w * beta[k, 1]
        a2 += w2 * m + 2.0 * w1 * beta[k, 1]
        b += w
        b1 += w1
        b2 += w2
    if b <= 1e-300:
        out[0] = out[1] = out[2] = 0.0
        return
    y = a / b
    y1 = (a1 - y * b1) / b
    out[0] = y
    out[1] = y1
    out[2] = (a2 - 2.0 * y1 * b1 - y * b2) / b
