"""What the rolling student shows on the dashboard, at the logger's decimated rates.

Scalars (``common.dashboard_rolling.ROLLING_STUDENT_SCALARS``, 100 Hz): the stroke, the
Kalman-filtered f_y (and |f_y| beside P2's thresholds) and f_z with its reference, γ, H and
δy, the dough's thickness and the pin's sinkage, the stage, the network. The arm and the pin's
axis at the spatial rate (30 Hz); the dough's profile along the stroke at ``PROFILE_HZ``; a
line of the phase's log on each change of phase, stage or stroke. It only reads the station:
the run is the same with and without it.
"""

from __future__ import annotations

import numpy as np

from common.dashboard import delay_ms, is_due, samples_per_tick
from common.dashboard_rolling import PROFILE_HZ, pin_ends, thickness_profile
from student_station.rolling.controller import Stage
from student_station.rolling.phase import ROLLED_HALF_M

_NAN = float("nan")


def _span(inside: np.ndarray) -> slice:
    """The cells where ``inside`` holds (contiguous: a band of the grid) as a slice."""
    at = np.flatnonzero(inside)
    return slice(int(at[0]), int(at[-1]) + 1)


class StudentDashboardFeed:
    """Feeds ``log`` (a rolling logger: ``due_scalar``, ``scalars``, ``arm``, ``pin``,
    ``profile``, ``phase``) from a :class:`RollingStudentStation` once a tick."""

    def __init__(self, log, scenario, dt: float) -> None:
        self.log = log
        self.scenario = scenario
        self._r_profile = samples_per_tick(dt, PROFILE_HZ)
        self._thresholds = (scenario.criteria.success_fy, scenario.criteria.stuck_fy)
        self._dough = None  # the piece the cached figures belong to
        self._thickness_mm = _NAN  # the rolled zone's mean, refreshed with the profile
        self._zone: tuple = ()  # the rolled zone's cells in the grid of ``_dough``
        self._half = 0.0  # half the width the profile averages over (m)
        self._text_key: tuple | None = None

    def __call__(self, st, t: float) -> None:
        log, k = self.log, st.k
        if log.due_scalar(k):
            self._scalars(st, t)
            self._phase_text(st, t)
        if log.due_spatial(k):
            robot = st.arm.robot
            log.arm(t, None, robot.dyn.skeleton(), robot.x, st.arm.control.kf.f, q=robot.q)
            log.pin(t, None, pin_ends(robot.x, robot.dyn.R[:, 0], self.scenario.roller.length_m))
        if is_due(k, self._r_profile) and st.arm.dough is not None:
            self._profile(st, t)

    def _scalars(self, st, t: float) -> None:
        arm, run = st.arm, st.run
        ctl, x = arm.control, arm.robot.x
        f = ctl.kf.f
        rolling = run is not None and ctl.stage in (Stage.ROLL, Stage.TRANSITION_OUT)
        ref_y = float(run.last.x[1]) if run is not None else _NAN
        stroke = float(run.last.stroke) if rolling else -1.0
        sinkage = thickness = _NAN
        dough = arm.dough
        if dough is not None and dough is self._dough:  # Dough.top without numpy's scalar calls
            i = min(max(int((x[0] - dough.x0) / dough.cfg.cell_m[0]), 0), len(dough.x) - 1)
            j = min(max(int((x[1] - dough.y0) / dough.cfg.cell_m[1]), 0), len(dough.y) - 1)
            bottom = x[2] - self.scenario.roller.radius_m - dough.table_z
            sinkage = 1e3 * max(float(dough.h[i, j]) - bottom, 0.0)
            thickness = self._thickness_mm
        delay = st.link.delay_s
        # in the order of common.dashboard_rolling.ROLLING_STUDENT_SCALARS
        st_row = [float(x[1]), ref_y, float(x[2]), float(f[1]), abs(float(f[1])), float(f[2])]
        st_row += [float(ctl.f_d[2]), *self._thresholds]
        st_row += [float(run.gamma) if run is not None else 0.0]
        st_row += [run.h_now() if run is not None else 0.0, float(st.shared.delta_y[2])]
        st_row += [thickness, sinkage]
        st_row += [float(ctl.stage), stroke, delay_ms(delay)]
        st_row += [float(st.link.gaps)]
        self.log.scalars(t, None, st_row)

    def _profile(self, st, t: float) -> None:
        """The dough's top along the stroke under the pin's middle, and the rolled zone's mean
        thickness (the figure the verdicts use: ``Dough.summary``'s zone, its cells cached per
        piece of dough)."""
        dough = st.arm.dough
        if dough is not self._dough:
            cx, cy = dough.center
            half = 0.4 * dough.cfg.size_m[0]  # the middle 80% of the width, as Dough.summary
            self._zone = (
                _span(np.abs(dough.x - cx) <= half),
                _span(np.abs(dough.y - cy) <= ROLLED_HALF_M),
            )
            self._half = half
            self._dough = dough
        y, h = thickness_profile(dough.h, dough.x, dough.y, dough.center[0], self._half)
        pts = np.column_stack([np.full(len(y), dough.center[0]), y, dough.table_z + h])
        self.log.profile(t, None, pts)
        self._thickness_mm = 1e3 * float(dough.h[self._zone].mean())

    def _phase_text(self, st, t: float) -> None:
        run, ctl = st.run, st.arm.control
        if run is None:
            return
        stroke = int(run.last.stroke) if ctl.stage in (Stage.ROLL, Stage.TRANSITION_OUT) else -1
        key = (st.index, int(ctl.stage), stroke)
        if key == self._text_key:
            return
        self._text_key = key
        spec = run.spec
        dough = self.scenario.doughs[spec.dough]
        skill = f", skill {spec.skill}" if spec.skill is not None else ""
        where = f", stroke {stroke + 1}/{spec.strokes}" if stroke >= 0 else ""
        self.log.phase(
            t,
            None,
            f"phase {st.index + 1}/{len(self.scenario.phases)} {spec.name}: "
            f"{spec.control.value}, dough {spec.dough} ({dough.yield_pa:.0f} Pa){skill}; "
            f"{Stage(ctl.stage).name.lower()}{where}",
        )
