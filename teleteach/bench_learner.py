"""Learner benchmarks: its cost per tick, and its reproduction quality against a
batch-fitted rhythmic DMP of a published library (pydmps, the ``bench`` extra) on the same
demonstration."""

from __future__ import annotations

import math
import time

import numpy as np

from common.metrics import shifted_rmse
from student_station.learner import LearnerConfig, SkillLearner, SkillPlayer

DT = 0.001
CENTRE = np.array([0.45, 0.0, 0.2])


def _circle(t: np.ndarray, omega: float) -> tuple[np.ndarray, np.ndarray]:
    th = omega * t
    z = np.zeros_like(t)
    x = CENTRE + np.column_stack((0.08 * np.cos(th), -0.08 * np.sin(th), z))
    return x, np.column_stack((z, z, -12.0 + 6.0 * np.cos(th)))


def _demo(omega: float, periods: int, seed: int = 0):
    t = np.arange(0.0, periods * 2 * math.pi / omega, DT)
    x, f = _circle(t, omega)
    rng = np.random.default_rng(seed)
    return t, x + rng.normal(0, 5e-4, x.shape), f + rng.normal(0, 0.4, f.shape)


def learner_tick_us(seconds: float = 10.0) -> dict:
    """Cost of one learner tick (3 motion + 3 force dimensions, N = 50, M = 1). Learning runs
    every ``learn_every`` ticks, so the median is a playback tick and the mean the average."""
    t, x, f = _demo(2.4, int(seconds * 2.4 / (2 * math.pi)) + 1)
    learner = SkillLearner(LearnerConfig(), DT)
    n = min(len(t), int(seconds / DT))
    samples = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        learner.step(x[i], f[i], 0.0, DT)
        samples[i] = clock() - t0
    s = 1e6 * samples[n // 5 :]
    return {
        "median": float(np.median(s)),
        "p99": float(np.percentile(s, 99)),
        "mean": float(np.mean(s)),
        "learn_every": learner.every,
    }


def learner_quality(omega: float = 2.4, periods: int = 10) -> dict:
    """Reproduction RMSE (mm) against the noise-free shape, best time shift, for the online
    learner (after ``periods`` periods) and for pydmps' rhythmic DMP fitted in batch on the
    demonstration's last period (given the true period, which pydmps cannot find itself)."""
    t, x, f = _demo(omega, periods)
    learner = SkillLearner(LearnerConfig(), DT)
    for i in range(len(t)):
        learner.step(x[i], f[i], 0.0, DT)
    n_period = int(round(2 * math.pi / omega / DT))
    player = SkillPlayer(learner.skill())
    ours = np.array([player.step(DT)[0] for _ in range(2 * n_period)])
    t_next = t[-1] + DT * np.arange(1, 2 * n_period + 1)
    truth, _ = _circle(t_next, omega)
    shift = n_period // 4
    rmse_ours, _ = shifted_rmse(truth[:, :2], ours[:, :2], shift)
    result = {
        "omega_rad_s": omega,
        "periods": periods,
        "teleteach_rmse_mm": 1e3 * rmse_ours,
        "teleteach_omega_rad_s": learner.Omega,
    }
    try:
        from pydmps.dmp_rhythmic import DMPs_rhythmic
    except ImportError:
        result["pydmps_rmse_mm"] = None
        result["pydmps"] = "not installed: uv run --extra bench teleteach bench"
        return result
    last = x[-n_period:, :2].T  # (2, samples) one period, noisy
    dmp = DMPs_rhythmic(n_dmps=2, n_bfs=50, dt=2 * math.pi / n_period)
    dmp.imitate_path(y_des=last)
    dmp.reset_state()
    y, _, _ = dmp.rollout(timesteps=3 * n_period)
    theirs = y[n_period:]  # skip its first period (the transient from y0)
    truth_p, _ = _circle(t[-n_period:][0] + DT * np.arange(2 * n_period), omega)
    rmse_theirs, _ = shifted_rmse(truth_p[:, :2], theirs, shift)
    result["pydmps_rmse_mm"] = 1e3 * rmse_theirs
    return result
