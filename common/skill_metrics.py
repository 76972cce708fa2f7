"""Per-skill learning metrics of results.json from a run's decimated time series.

Given the scenario and the student's trace (time, autonomy level η, learned base frequency Ω, tool
x-y position and measured normal force), each skill gets the figures ``results.json`` reports:
when it became autonomous, how many demonstrated cycles that took, the frequency it reproduces,
and how well it reproduces the demonstrated shape and force during its hands-off window, compared
after the best time shift (the analytic shape is evaluated at ``t + τ``, τ within ± half a period).
Pure numpy: rows holding NaN (e.g. while the peer is absent) are ignored, quantity by quantity.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from common.scenario import Scenario, SkillSpec

COVERAGE_MIN = 0.95  # fraction of the hands-off window the samples must cover to judge it
SHIFT_RESOLUTION_S = 1e-4  # the best shift is refined down to this step (≤ 1 ms)
_COARSE_PER_HARMONIC = 32  # coarse shift grid: points per period per harmonic (at least 64)
_REFINE_POINTS = 21  # points of each local refinement grid (spanning ± the previous step)

SUMMARY_HEADER = ("skill", "learned", "cycles", "Ω learned/true", "motion", "force", "η min demo")


@dataclass(frozen=True)
class SkillCriteria:
    """The thresholds for calling a skill learned."""

    eta_autonomous: float = 0.99  # η that counts as autonomous (t_autonomous)
    eta_hold: float = 0.9  # η every hands-off sample must keep
    motion_rmse_m: float = 0.01  # m, largest shifted x-y RMSE in hands-off
    force_rmse_n: float = 2.0  # N, largest shifted fz RMSE in hands-off


def skill_metrics(
    scenario: Scenario,
    t: np.ndarray,
    eta: np.ndarray,
    omega: np.ndarray,
    xy: np.ndarray,
    fz: np.ndarray,
    criteria: SkillCriteria = SkillCriteria(),  # noqa: B008 - frozen, immutable default
) -> list[dict]:
    """The per-skill results of results.json, one dict per skill in scenario order, from the
    student's series sampled at times ``t`` (n,) s: autonomy ``eta`` (n,), learned base frequency
    ``omega`` (n,) rad/s, tool position ``xy`` (n, 2) m in the base frame (absolute) and normal
    force ``fz`` (n,) N. Keys: ``name, learned, t_start, t_autonomous, cycles_to_learn,
    omega_true, omega_learned, motion_rmse_m, force_rmse_n`` and the extras
    ``motion_shift_s, force_shift_s`` (best τ: the demonstrated shape at ``t + τ`` is compared with
    the sample at ``t``), ``eta_min_demo, eta_min_hands_off, omega_error, hands_off_samples``.
    Non-finite samples are ignored per quantity; undefined figures are None; a skill is learned
    only if its hands-off window is covered (≥ 95 %) by complete samples and every
    criterion holds."""
    t = np.asarray(t, dtype=float).reshape(-1)
    n = t.size
    eta = _column(eta, n, "eta")
    omega = _column(omega, n, "omega")
    fz = _column(fz, n, "fz")
    xy = np.asarray(xy, dtype=float)
    if xy.shape != (n, 2):
        raise ValueError(f"xy must have shape ({n}, 2) to match t, got {xy.shape}")
    order = np.argsort(t, kind="stable")
    t, eta, omega, xy, fz = t[order], eta[order], omega[order], xy[order], fz[order]
    center = np.asarray(scenario.center, dtype=float)
    series = _Series(t, eta, omega, xy, fz, _sample_step(t))
    return [_one_skill(skill, center, series, criteria) for skill in scenario.skills]


def summary_rows(skills: list[dict]) -> list[tuple[str, ...]]:
    """Human-readable rows of the per-skill results for the CLI's table (columns as in
    :data:`SUMMARY_HEADER`): name, learned, cycles to learn, Ω learned/true (rad/s), motion RMSE
    (mm), force RMSE (N) and the minimum η of the demo; "—" where a figure is undefined."""
    rows = []
    for s in skills:
        omega_learned = _fmt(s.get("omega_learned"), "{:.2f}")
        motion = s.get("motion_rmse_m")
        rows.append(
            (
                str(s["name"]),
                "yes" if s.get("learned") else "no",
                _fmt(s.get("cycles_to_learn"), "{:.1f}"),
                f"{omega_learned} / {_fmt(s.get('omega_true'), '{:.2f}')}",
                _fmt(None if motion is None else 1000.0 * motion, "{:.1f} mm"),
                _fmt(s.get("force_rmse_n"), "{:.2f} N"),
                _fmt(s.get("eta_min_demo"), "{:.2f}"),
            )
        )
    return rows


# --- internals ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Series:
    t: np.ndarray  # (n,) sorted, may hold NaN rows in the other columns
    eta: np.ndarray
    omega: np.ndarray
    xy: np.ndarray  # (n, 2)
    fz: np.ndarray
    step: float  # typical sample interval, s (nan if unknown)


def _column(values: np.ndarray, n: int, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size != n:
        raise ValueError(f"{name} must have {n} samples to match t, got {a.size}")
    return a


def _sample_step(t: np.ndarray) -> float:
    """Median interval between consecutive finite sample times (nan with fewer than two)."""
    d = np.diff(t[np.isfinite(t)])
    d = d[d > 0]
    return float(np.median(d)) if d.size else math.nan


def _one_skill(skill: SkillSpec, center: np.ndarray, s: _Series, c: SkillCriteria) -> dict:
    t0, t1, t2 = skill.t_start, skill.t_hands_off, skill.t_end
    finite_t = np.isfinite(s.t)
    in_skill = finite_t & (s.t >= t0) & (s.t < t2)
    in_demo = finite_t & (s.t >= t0) & (s.t < t1)
    in_hands_off = finite_t & (s.t >= t1) & (s.t < t2)
    has_eta = np.isfinite(s.eta)
    has_omega = np.isfinite(s.omega)
    has_xy = np.all(np.isfinite(s.xy), axis=1)
    has_fz = np.isfinite(s.fz)

    t_autonomous = _t_autonomous(s, in_skill & has_eta, in_demo & has_eta, c.eta_autonomous)
    cycles = None if t_autonomous is None else (t_autonomous - t0) * skill.omega / (2.0 * math.pi)

    if t_autonomous is None:
        demo_eta = in_demo & has_eta
    else:
        demo_eta = finite_t & has_eta & (s.t >= t0) & (s.t <= t_autonomous)
    eta_min_demo = _min(s.eta[demo_eta])
    hands_off_eta = s.eta[in_hands_off & has_eta]
    eta_min_hands_off = _min(hands_off_eta)

    omega_learned = _omega_learned(s.omega[in_hands_off & has_omega], s.omega[in_demo & has_omega])
    omega_error = None if omega_learned is None else abs(omega_learned - skill.omega) / skill.omega

    motion_rmse, motion_shift = _motion_fit(skill, center, s, in_hands_off & has_xy)
    force_rmse, force_shift = _force_fit(skill, s, in_hands_off & has_fz)

    complete = in_hands_off & has_eta & has_xy & has_fz
    covered = _coverage(s.t[complete], t1, t2, s.step) >= COVERAGE_MIN
    learned = (
        covered
        and t_autonomous is not None
        and t_autonomous < t1
        and bool(np.all(hands_off_eta >= c.eta_hold))
        and motion_rmse is not None
        and motion_rmse <= c.motion_rmse_m
        and force_rmse is not None
        and force_rmse <= c.force_rmse_n
    )
    return {
        "name": skill.name,
        "learned": bool(learned),
        "t_start": float(t0),
        "t_autonomous": t_autonomous,
        "cycles_to_learn": cycles,
        "omega_true": float(skill.omega),
        "omega_learned": omega_learned,
        "motion_rmse_m": motion_rmse,
        "force_rmse_n": force_rmse,
        "motion_shift_s": motion_shift,
        "force_shift_s": force_shift,
        "eta_min_demo": eta_min_demo,
        "eta_min_hands_off": eta_min_hands_off,
        "omega_error": omega_error,
        "hands_off_samples": int(np.count_nonzero(complete)),
    }


def _t_autonomous(
    s: _Series, skill_eta: np.ndarray, demo_eta: np.ndarray, eta_autonomous: float
) -> float | None:
    """When the skill reached autonomy (None if it did not), from its samples with η."""
    # autonomy *reached* in this skill: η ≥ 0.99 after its lowest point in the demo window (at a
    # skill change η is still 1 from the skill before until the operator's push brings it down,
    # and it may bounce back before the new skill is learned; if it never comes down, the skill
    # was autonomous from its start)
    autonomous = skill_eta & (s.eta >= eta_autonomous)
    if demo_eta.any():
        idx = np.flatnonzero(demo_eta)
        lowest = idx[np.argmin(s.eta[idx])]
        autonomous &= np.arange(s.t.size) >= lowest
    return float(s.t[np.argmax(autonomous)]) if autonomous.any() else None


def _omega_learned(omega_hands_off: np.ndarray, omega_demo: np.ndarray) -> float | None:
    """The learned Ω: its mean over the hands-off window, else its last value in the demo."""
    if omega_hands_off.size:
        return float(np.mean(omega_hands_off))
    if omega_demo.size:
        return float(omega_demo[-1])
    return None


def _motion_fit(
    skill: SkillSpec, center: np.ndarray, s: _Series, m: np.ndarray
) -> tuple[float | None, float | None]:
    """The x-y RMSE and best shift of the samples ``m`` against the demonstrated shape."""
    return _best_shift(
        lambda tau: center[:, None, None] + skill.position(skill.phase(s.t[m][None, :] + tau)),
        s.xy[m].T[:, None, :],
        skill,
        max(skill.x.harmonics, skill.y.harmonics),
    )


def _force_fit(skill: SkillSpec, s: _Series, f: np.ndarray) -> tuple[float | None, float | None]:
    """The normal force's RMSE and best shift of the samples ``f`` against the demonstrated."""
    return _best_shift(
        lambda tau: skill.fz.value(skill.phase(s.t[f][None, :] + tau))[None],
        s.fz[f][None, None, :],
        skill,
        skill.fz.harmonics,
    )


def _min(values: np.ndarray) -> float | None:
    return float(np.min(values)) if values.size else None


def _best_shift(
    reference: Callable[[np.ndarray], np.ndarray],
    signal: np.ndarray,
    skill: SkillSpec,
    harmonics: int,
) -> tuple[float | None, float | None]:
    """Smallest RMSE (Euclidean over the leading axis) between ``signal`` (d, 1, n) and
    ``reference(τ)`` (d, m, n) for shifts τ (m, 1) within ± half a period of the skill, and that
    τ (s). A coarse grid over the period, then local grids each 10× finer, down to
    :data:`SHIFT_RESOLUTION_S`; ties go to the smallest |τ|. (None, None) without samples."""
    if signal.shape[-1] == 0:
        return None, None
    period = 2.0 * math.pi / skill.omega
    half = period / 2.0

    def mse(taus: np.ndarray) -> np.ndarray:
        d = reference(taus[:, None]) - signal
        return np.mean(np.sum(d * d, axis=0), axis=-1)

    def pick(taus: np.ndarray) -> float:
        errors = mse(taus)
        return float(taus[np.lexsort((np.abs(taus), errors))[0]])

    coarse = max(64, _COARSE_PER_HARMONIC * max(harmonics, 1))
    step = period / coarse
    tau = pick(np.linspace(-half, half, coarse + 1))
    while step > SHIFT_RESOLUTION_S:
        tau = pick(tau + np.linspace(-step, step, _REFINE_POINTS))
        step /= (_REFINE_POINTS - 1) / 2
    tau = (tau + half) % period - half  # the shape is periodic: keep τ within ± half a period
    rmse = math.sqrt(max(float(mse(np.array([tau]))[0]), 0.0))
    return rmse, tau


def _coverage(t: np.ndarray, lo: float, hi: float, step: float) -> float:
    """Fraction of [lo, hi) covered by the samples ``t`` (sorted), each standing for ± one
    sample interval around it: jitter leaves no holes, a gap of g > 2·step loses g − 2·step, and a
    run stopping at ``hi − d`` covers about 1 − d / (hi − lo). 1 for an empty window, 0 without
    samples or a known interval."""
    if hi <= lo:
        return 1.0
    if t.size == 0 or not math.isfinite(step):
        return 0.0
    start = np.clip(t - step, lo, hi)
    end = np.clip(t + step, lo, hi)
    previous_end = np.concatenate(([lo], np.maximum.accumulate(end)[:-1]))
    covered = np.sum(np.maximum(end - np.maximum(start, previous_end), 0.0))
    return float(covered) / (hi - lo)


def _fmt(value: float | None, template: str) -> str:
    return "—" if value is None else template.format(value)
