"""The rolling student's closed-loop runs the arm tests share, each simulated once per process.

A run is one ``run_solo`` phase on a fresh piece of dough (``tests.dough_press.material``) at the
table's centre, with a :class:`StrokeReference` of ``scenarios/dough.toml``'s stroke (±6 cm,
2.4 s, 3 strokes) pressing ``press_n``, optionally offset in x or in its commanded height z.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from common.dough import RollerConfig
from common.robot import SensorNoise
from common.sim_model import SceneConfig
from student_station.rolling.arm import RollingArmConfig
from student_station.rolling.controller import RollingControlConfig, Stage
from student_station.rolling.reference import StrokeReference
from student_station.rolling.solo import COL, SoloRun, run_solo
from student_station.transition import TransitionConfig
from tests.dough_press import material

CENTER = (0.50, 0.0)  # the dough's centre on the table
THICKNESS_M = 0.020  # material()'s h₀
# the pin's axis resting on the dough's top: the stroke reference's height
Z_REF = SceneConfig().table_height_m + THICKNESS_M + RollerConfig().radius_m
AMPLITUDE_M, DURATION_S, STROKES = 0.06, 2.4, 3  # scenarios/dough.toml's [stroke]


class Spec(NamedTuple):
    """One closed-loop run: the dough's σ_y, the press, the noise's seed and offsets."""

    yield_pa: float
    press_n: float  # |f_d| (N), pressing down
    seed: int = 0
    dz_m: float = 0.0  # the reference's height above Z_REF
    dx_m: float = 0.0  # the reference's x off the dough's centre
    t_s: float = 0.25  # the transition window T of P2 (20)
    thickness_m: float = THICKNESS_M  # the dough's h₀ (the reference stays at Z_REF)
    amplitude_m: float = AMPLITUDE_M
    duration_s: float = DURATION_S
    strokes: int = STROKES

    def arm(self) -> RollingArmConfig:
        control = RollingControlConfig(transition=TransitionConfig(t_s=self.t_s))
        return RollingArmConfig(control=control, seed=self.seed)

    def reference(self) -> StrokeReference:
        center = (CENTER[0] + self.dx_m, CENTER[1])
        return StrokeReference(
            center, Z_REF + self.dz_m, self.amplitude_m, self.duration_s, self.strokes,
            -self.press_n,
        )  # fmt: skip


def simulate(spec: Spec) -> SoloRun:
    """The run of ``spec``, simulated afresh."""
    dough = material(spec.yield_pa, thickness_m=spec.thickness_m)
    return run_solo(spec.arm(), dough, spec.reference(), CENTER)


@functools.cache
def solo(spec: Spec) -> SoloRun:
    """The run of ``spec``, simulated once per process (the result is shared: do not modify)."""
    return simulate(spec)


def true_force(spec: Spec, run: SoloRun) -> np.ndarray:
    """The noise-free sensed force (n, 3) of ``run``'s own trajectory: f_raw less the sensor's
    noise, which ``SensorNoise`` redraws bit for bit from the run's seed (one sample a tick)."""
    cfg = spec.arm()
    noise = SensorNoise(cfg.force_noise_n, np.random.default_rng(cfg.seed))
    n = len(run.trace)
    drawn = np.array([noise.sample() for _ in range(n)])
    return force(run, "f_raw") - drawn


def stage(run: SoloRun, which: Stage) -> np.ndarray:
    """The rows (bool mask) of ``run``'s trace in stage ``which``."""
    return run.trace[:, COL["stage"]] == int(which)


def column(run: SoloRun, name: str, rows: np.ndarray | None = None) -> np.ndarray:
    """The trace's column ``name`` (``solo.COLUMNS``), over ``rows`` if given."""
    values = run.trace[:, COL[name]]
    return values if rows is None else values[rows]


def thinning(run: SoloRun, rolled_half_m: float = 0.04) -> float:
    """The rolled zone's relative thinning over the phase (0.2: 20% thinner)."""
    return 1.0 - run.dough.summary(rolled_half_m).mean_thickness_m / run.thickness0_m


def longest_above(values: np.ndarray, threshold: float, dt_s: float = 0.001) -> float:
    """The longest stretch (s) of consecutive samples with |value| > ``threshold``."""
    best = run = 0
    for above in np.abs(values) > threshold:
        run = run + 1 if above else 0
        best = max(best, run)
    return best * dt_s


def command_step(run: SoloRun, before: Stage, after: Stage) -> float:
    """The largest per-tick change (N, any axis) of the commanded task force from the last
    tick of stage ``before`` to the first of stage ``after``: a transition's window with the
    ticks that enter and leave it."""
    st = column(run, "stage")
    first = np.flatnonzero(st == int(before))[-1]
    last = np.flatnonzero(st == int(after))[0]
    u = run.trace[first : last + 1, COL["u_x"] : COL["u_z"] + 1]
    return float(np.abs(np.diff(u, axis=0)).max())


def force(run: SoloRun, which: str) -> np.ndarray:
    """The sensed force (n, 3) N of ``run``: ``"f_kf"`` filtered, ``"f_raw"`` raw."""
    return run.trace[:, COL[f"{which}_x"] : COL[f"{which}_z"] + 1]
