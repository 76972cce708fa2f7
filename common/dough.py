"""Pizza dough under a rolling pin (P2 §IV), as the student's world: pure numpy and one kernel.

The dough is a grid of rest thicknesses h(x, y) on the table. Each cell is a Winkler column,
elastic (modulus E) and then visco-plastic (Bingham: yield stress σ_y, viscosity η); the pin
is a cylinder of radius R and length L with its axis along base x, pressed and rolled along y.
The pressure acts normal to the pin's surface, so the force passes through its axis:
F_z = Σ p ΔA up, F_y = −Σ p Δx Δz_s against the front arc (the elastic rear arc pushes
forward), F_x a regularised sliding friction along the axis. A column that yields loses
height; its slice's lost volume moves to the bow ahead of the pin and to the sheet's free end
behind it, split by how open the gap under the pin still is.

What this gives, from the physics rather than a script: the pin sinks deeper into a softer
dough (its pressure is capped near σ_y, so it needs more contact to carry the same force);
the rolling resistance grows with the front contact height, hence with sinkage and normal
force; the dough thins pass after pass and keeps its volume; a soft dough under too much
force lets the pin reach the table, the gap closes, all the displaced dough goes ahead and
the bow grows without bound: the pin is stuck; a stiff dough barely yields and barely thins.

Only the world (``PandaSim``) and the metrics read the dough: controllers and learners see the
sensed force and the robot's kinematics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from common import dough_kernel as K


def _check(name: str, value: float, lo: float, hi: float, unit: str) -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}] {unit}, got {value}")


@dataclass(frozen=True)
class RollerConfig:
    """The rolling pin on the student's flange, its axis along base x."""

    radius_m: float = 0.03
    length_m: float = 0.26
    mass_kg: float = 0.35
    offset_m: float = 0.11  # flange to the pin's axis along the tool axis

    def __post_init__(self) -> None:
        _check("radius_m", self.radius_m, 0.005, 0.1, "m")
        _check("length_m", self.length_m, 0.02, 0.6, "m")
        _check("mass_kg", self.mass_kg, 0.01, 3.0, "kg")
        _check("offset_m", self.offset_m, 0.02, 0.3, "m")


@dataclass(frozen=True)
class DoughConfig:
    """One piece of dough: its material, its shape and its grid.

    Defaults: P2's medium dough (the one of the demonstration), E = 16 σ_y (a yield strain of
    6%), η = 200 Pa s; the soft and stiff doughs of ``scenarios/dough.toml`` differ in σ_y.
    """

    yield_pa: float = 1200.0  # σ_y
    modulus_pa: float = 19200.0  # E
    viscosity_pa_s: float = 100.0  # Bingham η
    # τ_r of the viscoelastic column below yield, p = E (ε + τ_r ε̇): dough's loss tangent
    # ωτ_r is 0.2-0.5 at the contact's 20-40 rad/s
    retardation_s: float = 0.01
    hardening: float = 0.0  # m of σ_y(h) = σ_y (h₀/h)^m: thinner dough is harder to roll
    thickness_m: float = 0.020  # h₀
    size_m: tuple[float, float] = (0.20, 0.16)  # across the pin (x) × along the stroke (y)
    ripple_m: float = 0.0003  # amplitude of the thickness ripple of a real piece
    friction: float = 0.2  # sliding along the pin's axis
    cell_m: tuple[float, float] = (0.01, 0.001)  # Δx across the stroke, Δy along it
    patch_m: tuple[float, float] = (0.30, 0.40)  # the grid around the dough (it lengthens)
    seed: int = 0

    def __post_init__(self) -> None:
        _check("yield_pa", self.yield_pa, 1.0, 1e5, "Pa")
        _check("modulus_pa", self.modulus_pa, 1.05 * self.yield_pa, 1e7, "Pa (above yield_pa)")
        _check("viscosity_pa_s", self.viscosity_pa_s, 0.0, 1e5, "Pa s")
        _check("retardation_s", self.retardation_s, 0.0, 1.0, "s")
        _check("hardening", self.hardening, 0.0, 2.0, "")
        _check("thickness_m", self.thickness_m, 0.002, 0.08, "m")
        shape = zip(self.size_m, self.cell_m, self.patch_m, strict=True)
        for k, (size, cell, patch) in enumerate(shape):
            _check(f"size_m[{k}]", size, 0.02, 0.5, "m")
            _check(f"cell_m[{k}]", cell, 0.0002, 0.02, "m")
            _check(f"patch_m[{k}]", patch, size, 1.0, "m (at least the dough's size)")
        _check("ripple_m", self.ripple_m, 0.0, 0.2 * self.thickness_m, "m")
        _check("friction", self.friction, 0.0, 2.0, "")


class DoughContact(NamedTuple):
    """What one tick of rolling gives.

    ``force`` (3,) N on the pin, applied at ``point`` (3,) on its axis; ``sinkage_m`` how deep
    the pin's lowest line is below the dough top in its footprint; ``contact_m`` the contact
    length ahead of the axis; ``phi`` the share of displaced dough pushed ahead; ``gap_m``
    between the pin and the table; ``yielding`` whether any column flowed.
    """

    force: np.ndarray
    point: np.ndarray
    sinkage_m: float
    contact_m: float
    phi: float
    gap_m: float
    yielding: bool


class DoughSummary(NamedTuple):
    """The dough's state, for the metrics (lengths in m, volumes in m³)."""

    mean_thickness_m: float  # of the rolled zone
    min_thickness_m: float
    length_m: float  # along the stroke, mean over the slices under the pin
    volume_m3: float
    volume_error: float  # relative to the volume placed
    torn_fraction: float  # of the rolled zone thinner than 2 mm


class Dough:
    """A piece of dough centred at ``center`` (x, y) on a table top at ``table_z``."""

    def __init__(
        self, cfg: DoughConfig, roller: RollerConfig, center: tuple[float, float], table_z: float
    ) -> None:
        self.cfg, self.roller = cfg, roller
        self.center = (float(center[0]), float(center[1]))
        self.table_z = float(table_z)
        dx, dy = cfg.cell_m
        nx, ny = (int(round(p / c)) for p, c in zip(cfg.patch_m, cfg.cell_m, strict=True))
        self.x0 = self.center[0] - 0.5 * nx * dx
        self.y0 = self.center[1] - 0.5 * ny * dy
        self.x = self.x0 + (np.arange(nx) + 0.5) * dx  # cell centres
        self.y = self.y0 + (np.arange(ny) + 0.5) * dy
        self.h = np.zeros((nx, ny))
        inside_x = np.abs(self.x - self.center[0]) <= 0.5 * cfg.size_m[0]
        inside_y = np.abs(self.y - self.center[1]) <= 0.5 * cfg.size_m[1]
        self.h[np.ix_(inside_x, inside_y)] = cfg.thickness_m * self._rim(inside_y)
        if cfg.ripple_m > 0.0:
            self.h[np.ix_(inside_x, inside_y)] += self._ripple(inside_x.sum(), inside_y.sum())
        self.volume0 = self.volume()
        self._geo = np.zeros(K.GEO_SIZE)
        self._geo[[K.X0, K.Y0, K.DX, K.DY, K.Z_TABLE]] = self.x0, self.y0, dx, dy, self.table_z
        self._geo[[K.RADIUS, K.LENGTH]] = roller.radius_m, roller.length_m
        self._geo[[K.MODULUS, K.YIELD, K.VISCOSITY]] = (
            cfg.modulus_pa, cfg.yield_pa, cfg.viscosity_pa_s
        )  # fmt: skip
        self._geo[[K.HARDENING, K.H_REF]] = cfg.hardening, cfg.thickness_m
        self._geo[[K.FRICTION, K.V_EPS, K.H_MIN]] = cfg.friction, 0.005, 1e-5
        self._geo[K.RETARDATION] = cfg.retardation_s
        self._out = np.zeros(K.OUT_SIZE)
        self._pos, self._vel = np.zeros(3), np.zeros(3)
        self.force = np.zeros(3)  # the last step's force on the pin
        self.point = np.zeros(3)
        self.flowed_m3 = 0.0  # volume moved by plastic flow so far

    def _rim(self, inside_y: np.ndarray) -> np.ndarray:
        """The dough's thickness profile along the stroke, as a share of h₀: flat, with
        rounded ends (a quarter ellipse as long as the dough is thick), as a real piece is."""
        edge = 0.5 * self.cfg.size_m[1] - np.abs(self.y[inside_y] - self.center[1])
        r = self.cfg.thickness_m
        u = np.clip(edge / r, 0.0, 1.0)
        return np.sqrt(1.0 - (1.0 - u) ** 2)

    def _ripple(self, nx: int, ny: int) -> np.ndarray:
        """A smooth thickness ripple (about 2 cm correlation along y), its peak ``ripple_m``."""
        rng = np.random.default_rng(self.cfg.seed)
        noise = rng.normal(size=(nx, ny + 80))
        kernel = np.exp(-0.5 * (np.arange(-40, 41) * self.cfg.cell_m[1] / 0.01) ** 2)
        smooth = np.array([np.convolve(row, kernel, mode="valid") for row in noise])[:, :ny]
        return self.cfg.ripple_m * smooth / max(np.abs(smooth).max(), 1e-12)

    def step(
        self, pos: np.ndarray, vel: np.ndarray, dt: float, commit: bool = True
    ) -> DoughContact:
        """The pin's axis at ``pos`` moving at ``vel`` for ``dt``: its force, and (with
        ``commit``) the dough's flow during the step."""
        self._pos[:] = pos
        self._vel[:] = vel
        out = self._out
        K.dough_step(self.h, self._geo, self._pos, self._vel, float(dt), commit, out)
        self.force[:] = out[K.FX], out[K.FY], out[K.FZ]
        self.point[:] = out[K.X_COP], self._pos[1], self._pos[2]
        self.flowed_m3 += out[K.FLOWED]
        return DoughContact(
            self.force.copy(), self.point.copy(), float(out[K.SINKAGE]), float(out[K.CONTACT]),
            float(out[K.PHI]), float(out[K.GAP]), bool(out[K.YIELDED] > 0.0),
        )  # fmt: skip

    def step_into(self, pos: np.ndarray, vel: np.ndarray, dt: float) -> None:
        """:meth:`step` without building the result: the force and point are in ``force``
        and ``point`` (the simulator's per-tick path)."""
        out = self._out
        K.dough_step(self.h, self._geo, pos, vel, dt, True, out)
        self.force[0], self.force[1], self.force[2] = out[K.FX], out[K.FY], out[K.FZ]
        self.point[0], self.point[1], self.point[2] = out[K.X_COP], pos[1], pos[2]
        self.flowed_m3 += out[K.FLOWED]

    def volume(self) -> float:
        return float(self.h.sum() * self.cfg.cell_m[0] * self.cfg.cell_m[1])

    def top(self, x: float, y: float) -> float:
        """Height of the dough's top at (x, y) (the table's where there is none)."""
        i = int(np.clip((x - self.x0) / self.cfg.cell_m[0], 0, len(self.x) - 1))
        j = int(np.clip((y - self.y0) / self.cfg.cell_m[1], 0, len(self.y) - 1))
        return self.table_z + float(self.h[i, j])

    def summary(self, rolled_half_m: float) -> DoughSummary:
        """Figures of the rolled zone, |y − y_centre| ≤ ``rolled_half_m`` over the middle 80%
        of the dough's width."""
        cx, cy = self.center
        sx = np.abs(self.x - cx) <= 0.4 * self.cfg.size_m[0]
        sy = np.abs(self.y - cy) <= rolled_half_m
        zone = self.h[np.ix_(sx, sy)]
        length = float((self.h[sx] > 1e-3).sum(axis=1).mean() * self.cfg.cell_m[1])
        volume = self.volume()
        return DoughSummary(
            float(zone.mean()), float(zone.min()), length, volume,
            abs(volume - self.volume0) / self.volume0, float((zone < 0.002).mean()),
        )  # fmt: skip
