"""The student station's decimated trace: its signals and the row recorded on a due tick."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.messages import TeacherState
from student_station.reference import Reference

if TYPE_CHECKING:
    from student_station.station import StudentStation

TRACE_COLUMNS = {  # the trace's signals and their widths
    "t": 1,
    "t_clock": 1,
    "x": 3,
    "x_t": 3,
    "f_ext": 3,
    "f_h": 3,
    "present": 1,
    "coupling": 1,
    "eta": 1,
    "omega": 1,
    "x_ref": 3,
    "f_ref": 3,
    "I_h": 1,
    "I_s": 1,
    "tank_j": 1,
    "tank_scale": 1,
    "tdpa_e_in": 1,
    "tdpa_e_out": 1,
    "tdpa_observed": 1,
    "tdpa_beta": 1,
    "tdpa_drift": 3,
}


def record_trace(
    station: StudentStation, teacher: TeacherState, ref: Reference, w: float, x: np.ndarray
) -> None:
    """One row of the station's trace."""
    tdpa = station.tdpa
    station.trace.record(
        t=station.sim_time(),
        t_clock=station.clock(),
        x=x,
        x_t=teacher.x,
        f_ext=station.f_ext,
        f_h=teacher.f_h,
        present=float(station.link.present),
        coupling=w,
        eta=station.eta,
        omega=ref.omega,
        x_ref=ref.x_ref,
        f_ref=ref.f_ref,
        I_h=station.autonomy.terms[1],
        I_s=station.autonomy.terms[2],
        tank_j=station.tank.level_j,
        tank_scale=station.tank_scale,
        tdpa_e_in=tdpa.port.e_in,
        tdpa_e_out=tdpa.port.e_out,
        tdpa_observed=min(tdpa.port.observed_j, tdpa.force_port.observed_j),
        tdpa_beta=tdpa.beta,
        tdpa_drift=tdpa.drift,
    )
