"""The dashboard of the rolling stations (P2's dough): their signals, their layout, their
logger (:class:`RollingLogger`).

Beside what every station logs (the arm, the scalars, under ``/<role>/...``), the rolling
student logs the pin (``/student/pin``, LineStrips3D: its axis, drawn as thick as the pin, at
the tool's pose), the dough's thickness along the stroke (``/student/dough/profile``,
LineStrips3D: the top of the dough under the pin's middle, in the world, a few times a second)
and the phase (``/student/phase``, TextLog: its name, control, dough and stage, on each
change). The thresholds of P2's verdicts (success below 2 N, stuck above 6 N, the scenario's
``[criteria]``) are scalar series beside |f_y|.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from common.dashboard import ROLES, SIM_TIME, DashboardConfig
from common.dashboard_arrow import send_strips
from common.dashboard_blueprint import BLUE, GREEN, ORANGE, PURPLE, RED, ROLE_COLOR, _series_view
from common.dashboard_blueprint import _world_view as _arms_view
from common.dashboard_logger import StationLogger, _time_columns
from common.errors import ConfigError

_log = logging.getLogger("teleteach.dashboard")
PROFILE = "rolling"  # the dashboard profile of the rolling stations (the periodic ones: None)
PROFILE_HZ = 5.0  # the thickness profile's rate (Hz of simulated time)
PROFILE_POINTS_MAX = 240  # points of one profile (the dough's 1 mm cells, thinned)

# Scalar signals of each rolling station, relative to its root (/<role>/...), in the order a
# station passes its rows.
ROLLING_STUDENT_SCALARS = (
    "position/y",
    "reference/y",
    "position/z",
    "force/fy",
    "force/fy_abs",
    "force/fz",
    "force/fz_ref",
    "force/success_fy",
    "force/stuck_fy",
    "correction/gamma",
    "correction/h_n",
    "correction/delta_n",
    "dough/thickness_mm",
    "dough/sinkage_mm",
    "stage",
    "stroke",
    "network/delay_ms",
    "network/lost",
)
ROLLING_TEACHER_SCALARS = (
    "render/fy",
    "render/fz",
    "operator/fz",
    "correction/gamma",
    "correction/u_n",
    "network/delay_ms",
    "network/lost",
)
ROLLING_SCALARS = {"student": ROLLING_STUDENT_SCALARS, "teacher": ROLLING_TEACHER_SCALARS}

_WOOD = (191, 140, 89)
_DOUGH = (235, 200, 120)
# Legend name and colour of the rolling signals (None: the station's colour).
_SERIES = {
    "position/y": ("y pin [m]", BLUE),
    "reference/y": ("y reference [m]", ORANGE),
    "position/z": ("z pin [m]", BLUE),
    "force/fy": ("f_y (Kalman) [N]", BLUE),
    "force/fy_abs": ("|f_y| (Kalman) [N]", PURPLE),
    "force/fz": ("f_z (Kalman) [N]", BLUE),
    "force/fz_ref": ("f_z reference [N]", ORANGE),
    "force/success_fy": ("success below [N]", GREEN),
    "force/stuck_fy": ("stuck above [N]", RED),
    "correction/gamma": ("γ correction button", RED),
    "correction/h_n": ("H: learned offset [N]", PURPLE),
    "correction/delta_n": ("δy: operator's offset [N]", ORANGE),
    "correction/u_n": ("u device output [N]", GREEN),
    "dough/thickness_mm": ("rolled zone thickness [mm]", BLUE),
    "dough/sinkage_mm": ("pin sinkage [mm]", ORANGE),
    "render/fy": ("f_y rendered [N]", GREEN),
    "render/fz": ("f_z rendered [N]", GREEN),
    "operator/fz": ("f_z operator's hand [N]", RED),
    "stage": ("stage (0 hover … 3 roll … 6 done)", None),
    "stroke": ("stroke", None),
    "network/delay_ms": ("delay [ms]", None),
    "network/lost": ("lost", None),
}


def _world_view() -> rrb.Spatial3DView:
    """Both arms, the pin and the dough's profile on the table, in one 3-D view."""
    return _arms_view(
        ("/student/pin", "/student/dough/profile"),
        "World: student with its pin and the dough (front), teacher (y + 1 m)",
        ((1.9, -0.8, 1.0), (0.45, 0.3, 0.25)),
    )


def _profile_view(cx: float, cy: float, z: float) -> rrb.Spatial3DView:
    """The dough's thickness along the stroke seen from the side (looking along −x)."""
    return rrb.Spatial3DView(
        origin="/student/dough",
        contents=["/student/dough/profile", "/student/pin"],
        name="Dough thickness along the stroke (side view)",
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(cx + 0.35, cy, z + 0.02),
            look_target=(cx, cy, z),
            eye_up=(0.0, 0.0, 1.0),
        ),
        line_grid=rrb.LineGrid3D(visible=True, plane=rr.components.Plane3D.YZ, spacing=0.01),
    )


def rolling_blueprint(center_xy: tuple[float, float] = (0.5, 0.0)) -> rrb.Blueprint:
    """The rolling stations' layout: the 3-D world and the dough's side view on the left; |f_y|
    with P2's thresholds, f_z, the correction (γ, H, δy, u), the thickness, the stroke, the
    network and the phase's log on the right. ``center_xy``: the dough's centre (m)."""
    cx, cy = center_xy
    fy = _series_view(
        "|f_y| against P2's thresholds (success < 2 N, stuck > 6 N)",
        [f"/student/force/{n}" for n in ("fy_abs", "fy", "success_fy", "stuck_fy")],
    )
    fz = _series_view(
        "Press f_z: Kalman, reference, rendered, hand [N]",
        [
            "/student/force/fz",
            "/student/force/fz_ref",
            "/teacher/render/fz",
            "/teacher/operator/fz",
        ],
    )
    corr = _series_view(
        "Correction: γ, H and δy (student), u (teacher)",
        [f"/student/correction/{n}" for n in ("gamma", "h_n", "delta_n")]
        + ["/teacher/correction/gamma", "/teacher/correction/u_n"],
    )
    thick = _series_view(
        "Dough: rolled zone thickness and pin sinkage [mm]",
        ["/student/dough/thickness_mm", "/student/dough/sinkage_mm"],
    )
    stroke = _series_view(
        "Stroke: pin y vs reference [m]", ["/student/position/y", "/student/reference/y"]
    )
    stage = _series_view("Stage and stroke", ["/student/stage", "/student/stroke"])
    delay = _series_view(
        "Network delay [ms]", ["/student/network/delay_ms", "/teacher/network/delay_ms"]
    )
    phase = rrb.TextLogView(origin="/student/phase", contents=["/student/phase"], name="Phase")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(_world_view(), _profile_view(cx, cy, 0.21), row_shares=[3, 2]),
            rrb.Vertical(
                rrb.Horizontal(fy, fz, corr),
                rrb.Horizontal(thick, stroke, stage),
                rrb.Horizontal(phase, delay, column_shares=[2, 1]),
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=SIM_TIME, play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )


class RollingLogger(StationLogger):
    """A rolling station's :class:`StationLogger`: its scalars (:data:`ROLLING_SCALARS`), the
    arm, and for the student the pin (:meth:`pin`, batched like the arm), the dough's profile
    (:meth:`profile`) and the phase (:meth:`phase`)."""

    def __init__(
        self, stream: rr.RecordingStream | None, role: str, cfg: DashboardConfig, dt: float
    ) -> None:
        if role not in ROLES:
            raise ConfigError(f"RollingLogger role must be one of {ROLES}, got {role!r}")
        paths = ROLLING_SCALARS[role]  # one record batch a role per batch: the worker sends it
        # the student's tool is the pin (drawn by pin()), the teacher's the handle's pad
        tool = role == "teacher"
        super().__init__(stream, role, cfg, dt, paths, entities_per_send=len(paths), tool=tool)
        self._p_pts = np.zeros((self._cap_a, 2, 3))
        self._p_sim = np.zeros(self._cap_a)
        self._p_wall = np.zeros(self._cap_a)
        self._n_p = 0
        if stream is not None and not self._failed:
            self._failed = not _log_rolling_static(stream, role, self.scalar_paths, self._entity)

    def pin(self, t_sim: float, t_wall: float | None, ends: np.ndarray) -> None:
        """The pin's axis, ``ends`` (2, 3) [m] in the station's base frame (call with
        :meth:`arm`, at the spatial rate)."""
        if self.stream is None:
            return
        i = self._n_p
        np.add(ends, self._offset, out=self._p_pts[i])
        self._p_sim[i] = t_sim
        self._p_wall[i] = time.time() if t_wall is None else t_wall
        self._n_p = i + 1
        if self._n_p == self._cap_a:
            self._seal_pin()
        self.pump()

    def profile(self, t_sim: float, t_wall: float | None, points: np.ndarray) -> None:
        """The dough's top along the stroke, ``points`` (m, 3) [m] (one strip, replacing the
        last one)."""
        if self.stream is None:
            return
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError(f"{self.root}: profile points must be (m>=2, 3), got {pts.shape}")
        wall = time.time() if t_wall is None else t_wall
        strip = (pts + self._offset)[None]
        self._pending.append(("profile", np.array([t_sim]), np.array([wall]), strip))
        self.pump()

    def phase(self, t_sim: float, t_wall: float | None, text: str) -> None:
        """One line of the phase's log (on each change of phase, stage or stroke)."""
        if self.stream is None:
            return
        wall = time.time() if t_wall is None else t_wall
        self._pending.append(("phase", np.array([t_sim]), np.array([wall]), text))
        self.pump()

    def flush(self) -> None:
        if self.stream is not None and self._n_p:
            self._seal_pin()
        super().flush()

    def _seal_pin(self) -> None:
        n = self._n_p
        unit = ("pin", self._p_sim[:n].copy(), self._p_wall[:n].copy(), self._p_pts[:n].copy())
        self._pending.append(unit)
        self._n_p = 0

    def _send(self, unit: tuple) -> None:
        kind = unit[0]
        if kind not in ("pin", "profile", "phase"):
            super()._send(unit)
            return
        stream = self.stream
        if stream is None:
            return
        _, t_sim, t_wall, data = unit
        try:
            if kind == "phase":  # on a change of stage: the plain API is fine
                cols = _time_columns(t_sim, t_wall)
                stream.send_columns(f"{self.root}/phase", cols, rr.TextLog.columns(text=[data]))
            else:
                entity = f"{self.root}/pin" if kind == "pin" else f"{self.root}/dough/profile"
                if self._fast:
                    send_strips(stream, self._schemas, entity, t_sim, t_wall, data)
                else:
                    cols = _time_columns(t_sim, t_wall)
                    stream.send_columns(entity, cols, rr.LineStrips3D.columns(strips=data))
            self.units_sent += 1
        except Exception as e:  # never into the control loop
            self._report_failure(kind, e)


def _log_rolling_static(
    stream: rr.RecordingStream, role: str, paths: Sequence[str], entities: Sequence[str]
) -> bool:
    """The rolling signals' legend names and colours, the pin's and the profile's styles."""
    try:
        for name, entity in zip(paths, entities, strict=True):
            label, color = _SERIES.get(name, (name, None))
            stream.log(
                entity,
                rr.SeriesLines(
                    names=f"{role}: {label}", colors=[color or ROLE_COLOR[role]], widths=1.5
                ),
                static=True,
            )
        if role == "student":
            stream.log(
                "/student/pin", rr.LineStrips3D.from_fields(colors=[_WOOD], radii=0.03), static=True
            )
            stream.log(
                "/student/dough/profile",
                rr.LineStrips3D.from_fields(colors=[_DOUGH], radii=0.0015),
                static=True,
            )
    except Exception as e:
        _log.warning("Rerun: static logging for /%s failed (%s)", role, e)
        return False
    return True


def pin_ends(x: np.ndarray, axis: np.ndarray, length_m: float) -> np.ndarray:
    """The pin's two ends (2, 3) [m]: its centre ``x``, its unit ``axis``, its length."""
    half = 0.5 * length_m * np.asarray(axis, dtype=float)
    return np.array([x - half, x + half])


def thickness_profile(
    h: np.ndarray, x: np.ndarray, y: np.ndarray, x_center: float, half_width_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """The dough's thickness along the stroke: the mean of the grid ``h`` (nx, ny) [m] over the
    columns within ``half_width_m`` of ``x_center``, on every k-th cell of ``y`` so that at most
    :data:`PROFILE_POINTS_MAX` remain. Returns (y, thickness) [m]."""
    rows = np.flatnonzero(np.abs(x - x_center) <= half_width_m)
    step = max(1, -(-len(y) // PROFILE_POINTS_MAX))
    band = h[rows[0] : rows[-1] + 1, ::step]  # the columns are contiguous: a view
    return y[::step], band.sum(axis=0) / len(band)
