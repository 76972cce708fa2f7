"""How the dashboard looks: the blueprint (the layout the viewer opens on) and the static
entities that style each station's signals (legend names and colours, the arm, the force arrow,
the table), logged once when a station's logger starts."""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from common.dashboard import SIM_TIME

_log = logging.getLogger("teleteach.dashboard")

# Where each station's arm is drawn in the shared 3-D view: the teacher beside the student.
WORLD_OFFSET_M = {"student": (0.0, 0.0, 0.0), "teacher": (0.0, 1.0, 0.0)}
# The student's table (common.sim: half extents (0.35, 0.5, 0.02), top at z = 0.20, x = 0.55).
TABLE_CENTER_M = (0.55, 0.0, 0.18)
TABLE_HALF_SIZE_M = (0.35, 0.5, 0.02)
FORCE_ARROW_M_PER_N = 0.01  # 20 N draws a 0.2 m arrow

# The dashboard's palette (matplotlib's tab10), shared by both profiles.
BLUE, ORANGE, GREEN, RED, PURPLE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
)
# Legend name and colour of the known signals (entity path relative to the role root).
_SERIES = {
    "position/x": ("x (SR)", BLUE),
    "position/y": ("y (SR)", BLUE),
    "position/z": ("z (SR)", BLUE),
    "reference/x": ("x (DMP ref)", ORANGE),
    "reference/y": ("y (DMP ref)", ORANGE),
    "reference/z": ("z (DMP ref)", ORANGE),
    "force/fz": ("fz", BLUE),
    "force/fz_ref": ("fz ref", ORANGE),
    "render/fz": ("fz rendered", GREEN),
    "frequency/omega": ("Ω learned [rad/s]", PURPLE),
    "frequency/x": ("ω_x", BLUE),
    "frequency/y": ("ω_y", ORANGE),
    "frequency/z": ("ω_z", GREEN),
    "eta": ("η autonomy", BLUE),
    "operator_force": ("|F operator| [N]", RED),
    "network/delay_ms": ("delay [ms]", None),
    "network/lost": ("lost", None),
    "tdpa/observed_j": ("observed energy [J]", None),
}
ROLE_COLOR = {"student": BLUE, "teacher": GREEN}
# The colours of the DMP x-y strips, one per learned cycle in turn.
CYCLE_PALETTE = np.array(
    [
        (68, 1, 84),
        (72, 40, 120),
        (62, 74, 137),
        (49, 104, 142),
        (38, 130, 142),
        (31, 158, 137),
        (53, 183, 121),
        (109, 205, 89),
        (180, 222, 44),
        (253, 231, 37),
    ],
    dtype=np.uint8,
)


def _series_view(name: str, paths: Sequence[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin="/", contents=list(paths), name=name, plot_legend=rrb.PlotLegend(visible=True)
    )


def _world_view(
    student_extra: tuple[str, ...] = (),
    name: str = "World: student (front) and teacher (y + 1 m)",
    eye: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (1.6, -0.55, 0.95),
        (0.35, 0.5, 0.3),
    ),
) -> rrb.Spatial3DView:
    """Both arms, their force arrows and the world (the table) in one 3-D view, with the
    student's ``student_extra`` entities; ``eye`` = (the camera's position, its target)."""
    return rrb.Spatial3DView(
        origin="/",
        contents=[
            "/world/**",
            "/student/robot/**",
            "/student/arm",
            *student_extra,
            "/student/contact_force",
            "/teacher/robot/**",
            "/teacher/operator/**",
            "/teacher/arm",
            "/teacher/contact_force",
        ],
        name=name,
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=eye[0],
            look_target=eye[1],
            eye_up=(0.0, 0.0, 1.0),
        ),
    )


def _dmp_xy_view(cx: float, cy: float) -> rrb.Spatial3DView:
    """The learned DMP's x-y strips, seen from above, centred on (cx, cy)."""
    return rrb.Spatial3DView(
        origin="/student/dmp_xy",
        contents=["/student/dmp_xy"],
        name="Learned DMP x-y, one strip per cycle",
        # Looking down -z with +y up: x to the right, y up (a 2-D view would draw y down).
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(cx, cy, 0.4),
            look_target=(cx, cy, 0.0),
            eye_up=(0.0, 1.0, 0.0),
        ),
        line_grid=rrb.LineGrid3D(visible=True, plane=rr.components.Plane3D.XY),
        # Every cycle up to the time cursor, not only the latest.
        time_ranges=rrb.VisibleTimeRange(
            SIM_TIME,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    )


def blueprint(dmp_center_xy: tuple[float, float] = (0.55, 0.0)) -> rrb.Blueprint:
    """The layout the viewer opens on: the 3-D world and the learned x-y cycles on the left, the
    time series (position vs DMP reference per axis, forces, ω, η, network, TDPA) on the right.
    ``dmp_center_xy`` is where the top-down camera of the x-y view looks (the task centre)."""
    cx, cy = dmp_center_xy
    world = _world_view()
    dmp_xy = _dmp_xy_view(cx, cy)
    axes = [
        _series_view(
            f"{a}: SR position vs DMP reference [m]",
            [f"/student/position/{a}", f"/student/reference/{a}"],
        )
        for a in "xyz"
    ]
    force = _series_view(
        "Contact force fz and reference [N]",
        ["/student/force/fz", "/student/force/fz_ref", "/teacher/render/fz"],
    )
    omega = _series_view(
        "Frequencies ω_x, ω_y, ω_z, Ω [rad/s]",
        [f"/student/frequency/{a}" for a in ("omega", "x", "y", "z")],
    )
    autonomy = _series_view(
        "Autonomy η and operator force", ["/student/eta", "/teacher/operator_force"]
    )
    delay = _series_view(
        "Network delay [ms]", ["/student/network/delay_ms", "/teacher/network/delay_ms"]
    )
    lost = _series_view("Packets lost", ["/student/network/lost", "/teacher/network/lost"])
    tdpa = _series_view(
        "TDPA observed energy [J]", ["/teacher/tdpa/observed_j", "/student/tdpa/observed_j"]
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(world, dmp_xy, row_shares=[3, 2]),
            rrb.Vertical(
                rrb.Horizontal(*axes),
                rrb.Horizontal(force, omega, autonomy),
                rrb.Horizontal(delay, lost, tdpa),
            ),
            column_shares=[2, 3],
        ),
        # follow the newest data: live, the present; opening a saved run, its end
        rrb.TimePanel(timeline=SIM_TIME, play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )


def log_static(
    stream: rr.RecordingStream,
    role: str,
    scalar_paths: Sequence[str],
    entities: Sequence[str],
    offset: np.ndarray,
    table: bool,
) -> bool:
    """Log the static entities that style one station's signals under ``/<role>``: the view
    coordinates, each scalar's legend name and colour (``scalar_paths`` logged as
    ``entities``), the arm's and the force arrow's colours and sizes, the DMP strips' width
    (student), and with ``table`` the table, moved by ``offset``. False if logging failed (a
    warning says why)."""
    root = f"/{role}"
    try:
        stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name, entity in zip(scalar_paths, entities, strict=True):
            label, color = _SERIES.get(name, (name, None))
            if color is None:
                color = ROLE_COLOR[role]
            stream.log(
                entity,
                rr.SeriesLines(names=f"{role}: {label}", colors=[color], widths=1.5),
                static=True,
            )
        color = ROLE_COLOR[role]
        stream.log(
            f"{root}/arm",
            # thin: inside the meshes (common.dashboard_meshes), it shows where they are not
            rr.LineStrips3D.from_fields(colors=[color], radii=0.006),
            rr.Points3D.from_fields(colors=[(40, 40, 40)], radii=0.01),
            static=True,
        )
        stream.log(
            f"{root}/contact_force",
            rr.Arrows3D.from_fields(colors=[RED], radii=0.008),
            static=True,
        )
        if role == "student":
            stream.log(f"{root}/dmp_xy", rr.LineStrips3D.from_fields(radii=0.001), static=True)
        if table:
            stream.log(
                "/world/table",
                rr.Boxes3D(
                    centers=[np.add(TABLE_CENTER_M, offset)],
                    half_sizes=[TABLE_HALF_SIZE_M],
                    colors=[(153, 128, 102)],
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
    except Exception as e:
        _log.warning("Rerun: static logging for %s failed (%s)", root, e)
        return False
    return True
