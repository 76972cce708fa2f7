"""``teleteach learn``: the online learner run offline on a recorded demonstration."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from common.errors import TeleteachError
from common.metrics import shifted_rmse
from student_station.learner import LearnerConfig, SkillLearner, SkillPlayer

COLUMNS = ("t", "x", "y", "z", "fx", "fy", "fz")


class RecordingError(TeleteachError):
    """A recording cannot be learned from (names the file, the row or column, the reason)."""


def read_recording(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``t`` (n,), ``x`` (n, 3), ``f`` (n, 3) from a CSV with header t,x,y,z,fx,fy,fz."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise RecordingError(f"{path}: not a readable CSV file ({exc})") from None
    if not rows:
        raise RecordingError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise RecordingError(
            f"{path}: missing column(s) {', '.join(missing)}; the header must name "
            f"{','.join(COLUMNS)} (got {','.join(header)})"
        )
    index = [header.index(c) for c in COLUMNS]
    data = np.empty((len(rows) - 1, len(COLUMNS)))
    for r, row in enumerate(rows[1:]):
        for j, i in enumerate(index):
            try:
                data[r, j] = float(row[i])
            except (IndexError, ValueError):
                raise RecordingError(
                    f"{path}: row {r + 2}, column {COLUMNS[j]}: not a number "
                    f"({row[i] if i < len(row) else 'missing'!r})"
                ) from None
    bad = ~np.isfinite(data)
    if bad.any():
        r, j = np.argwhere(bad)[0]
        raise RecordingError(
            f"{path}: row {r + 2}, column {COLUMNS[j]}: {data[r, j]} is not finite"
        )
    if len(data) < 10:
        raise RecordingError(f"{path}: only {len(data)} samples; a demonstration needs more")
    t = data[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        r = int(np.argmax(steps <= 0.0))
        raise RecordingError(
            f"{path}: time is not strictly increasing at row {r + 3} (t = {t[r + 1]} after {t[r]})"
        )
    return t, data[:, 1:4], data[:, 4:7]


def resample(t, x, f, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear interpolation onto the learner's rate."""
    grid = np.arange(t[0], t[-1], dt)
    xi = np.column_stack([np.interp(grid, t, x[:, i]) for i in range(3)])
    fi = np.column_stack([np.interp(grid, t, f[:, i]) for i in range(3)])
    return grid, xi, fi


def learn(
    t: np.ndarray,
    x: np.ndarray,
    f: np.ndarray,
    cfg: LearnerConfig,
    dt: float = 0.001,
    progress: Callable[[int, int], None] | None = None,
    source: str = "recording",
):
    """Run the learner over a recording; returns the skill and its report."""
    grid, xi, fi = resample(t, x, f, dt)
    learner = SkillLearner(cfg, dt)
    n = len(grid)
    Omega = np.empty(n)
    for i in range(n):
        Omega[i] = learner.step(xi[i], fi[i], 0.0, dt).Omega
        if progress is not None and (i % 1000 == 0 or i == n - 1):
            progress(i + 1, n)
    omega = float(Omega[-1])
    period = 2.0 * math.pi / omega
    duration = float(grid[-1] - grid[0])
    if duration < 2.0 * period:
        raise RecordingError(
            f"{source}: {duration:.2f} s hold only {duration / period:.2f} periods of the "
            f"learned {omega:.3f} rad/s; the learner needs at least two"
        )
    off = np.abs(Omega / omega - 1.0) > 0.01
    t_conv = float(grid[np.nonzero(off)[0].max() + 1] - grid[0]) if off.any() else 0.0
    skill = learner.skill()
    player = SkillPlayer(skill)
    n2 = int(round(2.0 * period / dt))
    play_x, play_f = np.empty((n2, 3)), np.empty((n2, 3))
    for i in range(n2):
        xr, _, _, fr = player.step(dt)
        play_x[i], play_f[i] = xr, fr
    shift = n2 // 4
    motion, k = shifted_rmse(xi[-n2:], play_x, shift)
    force, _ = shifted_rmse(fi[-n2:], play_f, shift)
    report = {
        "omega_learned": omega,
        "t_converged_s": t_conv,
        "motion_rmse_m": motion,
        "force_rmse_n": force,
        "samples": int(len(t)),
        "periods": duration / period,
        "duration_s": duration,
        "best_shift_s": k * dt,
    }
    return skill, report
