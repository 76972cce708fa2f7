"""Learning a discrete DMP from a sampled demonstration: the forcing weights of P2 (7) by batch
least squares, the scaling rule, and the strokes of a back-and-forth demonstration (P2 §IV
learns one stroke from several).

Velocity and acceleration come from a Savitzky–Golay differentiator (a local cubic fitted by
least squares over a sliding window), not from P1's causal state-variable filter: the fit is
offline and sees the whole demonstration, so a zero-phase estimate is available. The
state-variable filter's group delay 2ζ/ω_c (57 ms at 25 rad/s, 2.4% of a 2.4 s stroke) would
shift the targets against the phase, and its start-up transient would corrupt the first
samples, where the stroke leaves its start: with its targets a fitted 12 cm min-jerk stroke
misses its demonstration by 4.3% of the amplitude, with these by 0.012%.

From a back-and-forth demonstration (t, P) with the stroke along column ``axis``:

    found = split_strokes(t, P[:, axis], v_min=0.005)
    s0 = found[0]
    scaled = scaled_dims(smooth_derivatives(t[s0], P[s0], 0.2)[0], floor)
    stroke = average_stroke(t, P, found, scaled)
    W = fit_forcing(stroke.t_s, stroke.P, cfg, scaled, window_s=0.2)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from student_station.dmp.basis import DiscreteBasis
from student_station.dmp.canonical import phase
from student_station.dmp.config import DMPConfig


class Stroke(NamedTuple):
    """One stroke shape, sampled."""

    t_s: np.ndarray  # (T,) s, from 0 to tau_s
    P: np.ndarray  # (T, D), in the forward direction
    tau_s: float  # s, its duration


def _sampling(t: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """t (T,), P (T, D) as float arrays and the sampling step (s); uniform sampling required."""
    t = np.asarray(t, dtype=float)
    P = np.asarray(P, dtype=float)
    if P.ndim == 1:
        P = P[:, None]
    if t.ndim != 1 or t.size < 3 or P.shape[0] != t.size:
        raise ValueError(f"t must be (T,) with T >= 3 and P (T, D), got {t.shape} and {P.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(P))):
        raise ValueError("t and P must be finite")
    steps = np.diff(t)
    dt = float(steps.mean())
    if not (dt > 0.0 and np.all(np.abs(steps - dt) <= 1e-3 * dt)):
        raise ValueError(f"t must be uniformly sampled (steps within 0.1%), got {steps.min()}..")
    return t, P, dt


def _cubic_rows(offsets: np.ndarray) -> np.ndarray:
    """(3, k, 4): the rows that map cubic coefficients to the value, first and second
    derivative at each offset (s)."""
    o, n = offsets[:, None], np.arange(4)
    return np.stack((o**n, n * o ** np.maximum(n - 1, 0), n * (n - 1) * o ** np.maximum(n - 2, 0)))


def smooth_derivatives(
    t: np.ndarray, P: np.ndarray, window_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, ṗ, p̈), each (T, D), from a cubic fitted over ``window_s`` (s) around each sample;
    the first and last half-windows use the fit of the first and last full window."""
    t, P, dt = _sampling(t, P)
    m = int(round(window_s / (2.0 * dt)))
    if not (m >= 2 and 2 * m + 1 <= t.size):
        raise ValueError(
            f"window_s must span 5 samples and at most the {t.size} samples, got {window_s}"
        )
    u = np.arange(-m, m + 1) * dt
    A = np.linalg.pinv(np.vander(u, 4, increasing=True))  # window → cubic coefficients
    coef = sliding_window_view(P, 2 * m + 1, axis=0) @ A.T  # (T − 2m, D, 4)
    out = np.empty((3, *P.shape))
    out[:, m : t.size - m] = np.moveaxis(coef[..., :3] * [1.0, 1.0, 2.0], -1, 0)
    out[:, :m] = _cubic_rows(u[:m]) @ coef[0].T  # the first window's cubic, extrapolated
    out[:, t.size - m :] = _cubic_rows(u[m + 1 :]) @ coef[-1].T
    return out[0], out[1], out[2]


def fit_forcing(
    t: np.ndarray,
    P: np.ndarray,
    cfg: DMPConfig,
    scaled: Sequence[bool],
    window_s: float = 0.1,
) -> np.ndarray:
    """Weights (D, N) of F, P2 (7), so that (6) reproduces the demonstration P (T, D) at t (T,).

    The DMP to replay it: p₀ = P[0], p_g = P[-1], τ_s = t[-1] − t[0]. Targets from the inverse
    of (6), F = τ_s² p̈ − α_z(β_z(p_g − p) − τ_s ṗ); the weights by batch least squares of F
    on the normalised basis of (7), Φ = ψ/Σψ · x · s_d, over all samples at once. Schaal's
    per-basis LWR, w_i = Σψ_i ξ F / Σψ_i ξ² (ξ = x s_d), smooths F a second time: at N = 50,
    overlap 0.5 it reproduces a clean stroke 15-30× less closely (a force dip: 1.15% of its
    depth, against 0.05%).
    """
    t, P, _ = _sampling(t, P)
    if len(scaled) != P.shape[1]:
        raise ValueError(f"scaled must have {P.shape[1]} flags, got {len(scaled)}")
    _, Pd, Pdd = smooth_derivatives(t, P, window_s)
    tau_s = t[-1] - t[0]
    p0, goal = P[0], P[-1]
    x = phase(t - t[0], tau_s, cfg.alpha_x)
    F = tau_s**2 * Pdd - cfg.alpha_z * (cfg.beta_z * (goal - P) - tau_s * Pd)  # inverse of (6)
    s = np.where(np.asarray(scaled, dtype=bool), goal - p0, 1.0)
    if np.any(s == 0.0):
        raise ValueError(f"a scaled dimension needs p_g != p0, got p0={p0}, goal={goal}")
    psi = DiscreteBasis(cfg).activations(x)  # (T, N)
    phi = psi / psi.sum(axis=1, keepdims=True) * x[:, None]  # (7) without s_d
    return np.linalg.lstsq(phi, F, rcond=None)[0].T / s[:, None]


def scaled_dims(P: np.ndarray, floor: np.ndarray | float, ratio: float = 0.1) -> tuple[bool, ...]:
    """Which dimensions of a demonstration P (T, D) scale F by (p_g − p₀): those where
    |p_g − p₀| exceeds ``ratio`` of the demonstrated range and the per-dimension ``floor``
    (e.g. 1 mm for a position, 0.1 N for a force). P[0] and P[-1] are taken as they are: give
    a smoothed or averaged stroke (a 0.3 N noise on one sample is a 0.5 N travel)."""
    P = np.asarray(P, dtype=float)
    if P.ndim != 2:
        raise ValueError(f"P must be (T, D), got shape {P.shape}")
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"ratio must be in (0, 1), got {ratio}")
    travel = np.abs(P[-1] - P[0])
    span = P.max(axis=0) - P.min(axis=0)
    return tuple(bool(b) for b in (travel > ratio * span) & (travel > np.asarray(floor)))


def _direction_runs(moving: np.ndarray, sign: np.ndarray) -> list[list[int]]:
    """[first, last] sample of each unbroken run of moving samples with one sign of ẏ."""
    runs: list[list[int]] = []
    for i in np.flatnonzero(moving):
        if runs and runs[-1][1] == i - 1 and sign[i] == sign[i - 1]:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return runs


def split_strokes(
    t: np.ndarray,
    y: np.ndarray,
    v_min: float,
    window_s: float = 0.1,
    min_stroke_s: float = 0.2,
) -> list[slice]:
    """Index ranges of the strokes of a back-and-forth demonstration y (T,) at t (T,).

    A stroke is an unbroken run of samples moving (|ẏ| ≥ v_min, ẏ smoothed over ``window_s``)
    in one direction; runs shorter than ``min_stroke_s`` are noise and dropped, and runs of one
    direction left side by side are one stroke (it slowed below v_min). Consecutive strokes are
    cut in the middle of the slow span between them (the reversal); the first and the last are
    extended by the median half-span of the reversals, and dropped if the data ends first.
    Neighbouring ranges share their boundary sample.
    """
    t, Y, dt = _sampling(t, y)
    if not v_min > 0.0:
        raise ValueError(f"v_min must be > 0, got {v_min}")
    _, yd, _ = smooth_derivatives(t, Y[:, 0], window_s)
    yd = yd[:, 0]
    runs = _direction_runs(np.abs(yd) >= v_min, np.sign(yd))
    runs = [r for r in runs if (r[1] - r[0]) * dt >= min_stroke_s]
    merged: list[list[int]] = []
    for r in runs:
        if merged and np.sign(yd[r[0]]) == np.sign(yd[merged[-1][1]]):
            merged[-1][1] = r[1]
        else:
            merged.append(list(r))
    if len(merged) < 2:
        raise ValueError(f"need at least two strokes above v_min = {v_min}, found {len(merged)}")
    gaps = [(a[1], b[0]) for a, b in zip(merged[:-1], merged[1:], strict=True)]
    cuts = [(a + b) // 2 for a, b in gaps]
    half = int(np.median([(b - a) // 2 for a, b in gaps]))
    bounds = [merged[0][0] - half, *cuts, merged[-1][1] + half]
    strokes = [slice(a, b + 1) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return [s for s in strokes if s.start >= 0 and s.stop <= t.size]


def average_stroke(
    t: np.ndarray, P: np.ndarray, strokes: Sequence[slice], scaled: Sequence[bool]
) -> Stroke:
    """The mean stroke of P (T, D) over ``strokes``, at the demonstration's sampling step.

    Each stroke is time-normalised to [0, 1]. A ``scaled`` dimension is normalised to
    (p − p(0))/(p(end) − p(0)), which maps a backward stroke onto the forward one (the
    direction of the first stroke), and rebuilt on the mean forward start and end; the other
    dimensions are averaged as they are. τ_s is the mean duration.
    """
    t, P, dt = _sampling(t, P)
    if not strokes or len(scaled) != P.shape[1]:
        raise ValueError(f"need strokes and {P.shape[1]} scaled flags, got {len(strokes)} strokes")
    mask = np.asarray(scaled, dtype=bool)
    tau_s = float(np.mean([t[s.stop - 1] - t[s.start] for s in strokes]))
    phi = np.linspace(0.0, 1.0, int(round(tau_s / dt)) + 1)
    shapes = np.empty((len(strokes), phi.size, P.shape[1]))
    for k, s in enumerate(strokes):
        tk = (t[s] - t[s.start]) / (t[s.stop - 1] - t[s.start])
        shapes[k] = np.stack([np.interp(phi, tk, col) for col in P[s].T], axis=1)
    start, end = shapes[:, 0, :], shapes[:, -1, :]
    travel = end - start
    if np.any(travel[:, mask] == 0.0):
        raise ValueError("a scaled dimension does not move in one of the strokes")
    backward = np.sign(travel) != np.sign(travel[0])
    fwd_start = np.where(backward, end, start).mean(axis=0)
    fwd_end = np.where(backward, start, end).mean(axis=0)
    unit = ((shapes - start[:, None]) / np.where(mask, travel, 1.0)[:, None]).mean(axis=0)
    mean = np.where(mask, fwd_start + (fwd_end - fwd_start) * unit, shapes.mean(axis=0))
    return Stroke(phi * tau_s, mean, tau_s)
