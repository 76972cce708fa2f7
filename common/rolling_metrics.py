"""Figures of one rolling phase (P2 §IV) from its trace, and the verdicts of its ``expect``.

The force figures use the Kalman-filtered force over the ROLL stage (as P2 reads its F/T
sensor): ``fy_max_n`` the largest |f_y| (the rolling resistance), ``fz_mean_n`` the mean normal
force (negative: pressing). The pin is ``stuck`` when |f_y| stays above ``stuck_fy`` for
``stuck_s`` (P2 Fig. 8), the dough ``finished`` when its rolled zone is thinner by
``finished_thinning`` at the phase's end, and the phase a ``success`` when finished, not stuck
and f_y under ``success_fy`` throughout (P2 Fig. 10). Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

from common.rolling_spec import Criteria, ExpectSpec

ROLL, TRANSITION_IN, TRANSITION_OUT = 3, 2, 4  # the controller's stages (rolling.Stage)


def longest_run_s(mask: np.ndarray, dt: float) -> float:
    """The longest unbroken run of True in ``mask``, in s."""
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best * dt


def phase_figures(
    t: np.ndarray,
    stage: np.ndarray,
    stroke: np.ndarray,
    f_kf: np.ndarray,
    u: np.ndarray,
    thickness0_m: float,
    thickness1_m: float,
    criteria: Criteria,
) -> dict:
    """One phase's figures from its trace: time (n,), controller stage (n,), stroke (n,),
    filtered force (n, 3), commanded task force (n, 3), and the rolled zone's mean thickness
    before and after."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.001
    roll = stage == ROLL
    if not roll.any():
        nan = math.nan
        return {"strokes_done": 0, "fy_max_n": nan, "fy_p95_n": nan, "fx_max_n": nan,
                "fz_mean_n": nan, "fz_std_n": nan, "stuck": False, "t_stuck_s": None,
                "time_above_stuck_s": 0.0, "thickness_start_m": thickness0_m,
                "thickness_end_m": thickness1_m, "thinning": 0.0, "finished": False,
                "success": False, "transition": None}  # fmt: skip
    fy = np.abs(f_kf[roll, 1])
    above = np.abs(f_kf[:, 1]) > criteria.stuck_fy
    run = longest_run_s(above & roll, dt)
    stuck = run >= criteria.stuck_s
    t_stuck = None
    if stuck:
        n = max(int(round(criteria.stuck_s / dt)), 1)
        hit = np.flatnonzero(np.convolve(above & roll, np.ones(n), "valid") >= n)
        t_stuck = float(t[hit[0] + n - 1])
    thinning = 1.0 - thickness1_m / thickness0_m
    finished = thinning >= criteria.finished_thinning
    fy_max = float(fy.max())
    return {
        "strokes_done": int(stroke[roll].max()) + 1,
        "fy_max_n": fy_max,
        "fy_p95_n": float(np.percentile(fy, 95)),
        "fx_max_n": float(np.abs(f_kf[roll, 0]).max()),
        "fz_mean_n": float(f_kf[roll, 2].mean()),
        "fz_std_n": float(f_kf[roll, 2].std()),
        "stuck": bool(stuck),
        "t_stuck_s": t_stuck,
        "time_above_stuck_s": float((above & roll).sum() * dt),
        "thickness_start_m": float(thickness0_m),
        "thickness_end_m": float(thickness1_m),
        "thinning": float(thinning),
        "finished": bool(finished),
        "success": bool(finished and not stuck and fy_max < criteria.success_fy),
        "transition": transition_figures(stage, f_kf, u),
    }


def transition_figures(stage: np.ndarray, f_kf: np.ndarray, u: np.ndarray) -> dict | None:
    """The largest per-tick change of the command in the P2 (20) windows, and the f_z
    overshoot over the force reached at the end of the roll's first half second."""
    window = (stage[1:] == TRANSITION_IN) | (stage[1:] == TRANSITION_OUT)
    if not window.any():
        return None
    du = np.abs(np.diff(u, axis=0))[window].max()
    roll = np.flatnonzero(stage == ROLL)
    settle = f_kf[roll[: min(len(roll), 2000)], 2]
    later = f_kf[roll[500:2000], 2] if len(roll) > 2000 else settle
    over = float(max(0.0, later.mean() - settle.min())) if len(settle) else math.nan
    return {"du_max_n": float(du), "fz_overshoot_n": over}


def rmse_after_shift(y: np.ndarray, y_ref: np.ndarray, max_shift: int) -> float:
    """RMSE between two sampled motions after the best shift of ``y`` by up to ``max_shift``
    samples, over their common length."""
    best = math.inf
    n = min(len(y), len(y_ref))
    for k in range(-max_shift, max_shift + 1):
        a = y[max(k, 0) : n + min(k, 0)]
        b = y_ref[max(-k, 0) : n - max(k, 0)]
        m = min(len(a), len(b))
        if m > 10:
            best = min(best, float(np.sqrt(np.mean((a[:m] - b[:m]) ** 2))))
    return best


def verdict(figures: dict, expect: ExpectSpec, strokes_after: np.ndarray | None = None) -> dict:
    """``expect`` checked against the figures: each key with its outcome, and ``passed``.
    ``strokes_after`` is f_y max per stroke (for ``after_stroke``)."""
    out: dict = {}
    checks = []
    for key in ("success", "stuck", "finished"):
        want = getattr(expect, key)
        if want is not None:
            out[key] = want
            checks.append(figures[key] == want)
    if expect.fy_max_gt is not None:
        out["fy_max_gt"] = expect.fy_max_gt
        checks.append(figures["fy_max_n"] > expect.fy_max_gt)
    if expect.fy_max_lt is not None:
        out["fy_max_lt"] = expect.fy_max_lt
        fy = figures["fy_max_n"]
        if expect.after_stroke is not None and strokes_after is not None:
            out["after_stroke"] = expect.after_stroke
            later = strokes_after[expect.after_stroke :]
            fy = float(np.max(later)) if len(later) else math.nan
        checks.append(fy < expect.fy_max_lt)
    if expect.fz_mean is not None:
        lo, hi = expect.fz_mean
        out["fz_mean"] = [lo, hi]
        checks.append(lo <= figures["fz_mean_n"] <= hi)
    for key, fig in (("effort_ratio_lt", "effort_ratio"), ("motion_rmse_y_lt", "motion_rmse_y_m")):
        bound = getattr(expect, key)
        if bound is not None:
            out[key] = bound
            value = figures.get(fig)
            checks.append(value is not None and value < bound)
    out["passed"] = bool(all(checks))
    return out
