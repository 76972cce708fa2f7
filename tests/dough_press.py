"""A rolling pin pressed by an ideal force source and driven along a stroke: the dough model
alone, without the robot (a 5 kg carriage on z, critically damped, a stiff table under it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.dough import Dough, DoughConfig, RollerConfig

TABLE_Z = 0.20
CENTER = (0.5, 0.0)


@dataclass
class Stroke:
    fy_max_n: float
    fy_p50_n: float
    fz_mean_n: float
    thickness_m: float  # rolled zone's mean after the stroke
    gap_min_m: float
    phi_max: float
    length_m: float


def material(yield_pa: float, **kw) -> DoughConfig:
    """A dough of yield stress σ_y with E = 16 σ_y, no ripple unless asked."""
    kw.setdefault("ripple_m", 0.0)
    return DoughConfig(yield_pa=yield_pa, modulus_pa=16.0 * yield_pa, **kw)


def min_jerk(t: float, duration: float, a: float, b: float) -> tuple[float, float]:
    s = min(max(t / duration, 0.0), 1.0)
    return (
        a + (b - a) * (10 * s**3 - 15 * s**4 + 6 * s**5),
        (b - a) * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
    )


def roll(
    cfg: DoughConfig,
    press_n: float,
    strokes: int = 4,
    amplitude_m: float = 0.07,
    duration_s: float = 2.4,
    x_m: float = CENTER[0],
    dt: float = 0.001,
    mass_kg: float = 5.0,
) -> tuple[Dough, list[Stroke]]:
    """Settle 1 s at the stroke's start pressing ``press_n``, then ``strokes`` minimum-jerk
    strokes between ±``amplitude_m``; figures per stroke."""
    roller = RollerConfig()
    dough = Dough(cfg, roller, CENTER, TABLE_Z)
    damping = 2.0 * np.sqrt(mass_kg * 2000.0)
    z = TABLE_Z + cfg.thickness_m + roller.radius_m + 0.002
    state = {"z": z, "zd": 0.0}
    pos, vel = np.zeros(3), np.zeros(3)

    def tick(y: float, yd: float):
        pos[:] = x_m, y, state["z"]
        vel[:] = 0.0, yd, state["zd"]
        c = dough.step(pos, vel, dt)
        pen = TABLE_Z + roller.radius_m - state["z"]
        f_table = 1e5 * pen - 600.0 * state["zd"] if pen > 0.0 else 0.0
        acc = (-press_n + c.force[2] + f_table - damping * state["zd"]) / mass_kg
        state["zd"] += acc * dt
        state["z"] += state["zd"] * dt
        return c

    for _ in range(int(1.0 / dt)):
        tick(-amplitude_m, 0.0)
    out = []
    for k in range(strokes):
        a, b = (-amplitude_m, amplitude_m) if k % 2 == 0 else (amplitude_m, -amplitude_m)
        fy, fz, gap, phi = [], [], [], []
        for n in range(int(round(duration_s / dt))):
            c = tick(*min_jerk(n * dt, duration_s, a, b))
            fy.append(abs(c.force[1]))
            fz.append(c.force[2])
            gap.append(c.gap_m)
            phi.append(c.phi)
        s = dough.summary(0.04)
        out.append(
            Stroke(
                max(fy),
                float(np.median(fy)),
                float(np.mean(fz)),
                s.mean_thickness_m,
                min(gap),
                max(phi),
                s.length_m,
            )  # fmt: skip
        )
    return dough, out


def press(cfg: DoughConfig, press_n: float, seconds: float = 2.0, dt: float = 0.001) -> float:
    """Sinkage (m) of the pin pressed ``press_n`` straight down into flat dough, at rest."""
    roller = RollerConfig()
    dough = Dough(cfg, roller, CENTER, TABLE_Z)
    mass, damping = 5.0, 2.0 * np.sqrt(5.0 * 2000.0)
    z, zd = TABLE_Z + cfg.thickness_m + roller.radius_m + 0.001, 0.0
    for _ in range(int(seconds / dt)):
        c = dough.step(np.array([CENTER[0], CENTER[1], z]), np.array([0.0, 0.0, zd]), dt)
        zd += (-press_n + c.force[2] - damping * zd) / mass * dt
        z += zd * dt
    return cfg.thickness_m - (z - roller.radius_m - TABLE_Z)
