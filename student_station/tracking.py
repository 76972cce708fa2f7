"""The student's teleoperation tracking figures (results.json ``teleop``): the SR against the
teacher, position in the table's plane and normal force, summed tick by tick."""

from __future__ import annotations

import math

from common.messages import TeacherState
from common.station_base import rms

RECOVERY_S = 0.05  # after a stall or stale data, ticks count as disturbed for this long


class TeleopTracking:
    """Same-instant tracking error: the teacher's position is carried forward from its stamp
    to now with its own velocity, so the figure does not depend on how old the last message
    happens to be (one tick in lockstep, a fraction of a ms over Zenoh).

    Undisturbed ticks and all ticks are summed apart. A tick is disturbed when the teacher's
    data is older than ``stale_s`` (the first-order hold), or was within the last
    ``RECOVERY_S``, or the station coasted through a stall then (:meth:`disturbed`; the VM
    freezes processes for tens of ms at times): those show in the all-ticks figures and the
    disturbed fraction, not in the controller's own tracking figure."""

    def __init__(self, stale_s: float) -> None:
        self.stale_s = stale_s
        self._sq = [0.0, 0.0]  # Σ xy error², Σ force error² over undisturbed ticks
        self._n = 0
        self._sq_all = [0.0, 0.0]  # the same over every tick
        self._n_all = 0
        self._disturbed_at = -math.inf  # clock time of the last stall or stale data

    def disturbed(self, now: float) -> None:
        self._disturbed_at = now

    def add(self, now: float, x, f_z: float, teacher: TeacherState) -> None:
        """One tick: the SR at ``x`` pressing ``f_z``, the teacher's last state."""
        age = max(now - teacher.t, 0.0)
        if age > self.stale_s:
            self._disturbed_at = now
        (x0, x1, _), (t0, t1, _), (v0, v1, _) = x.tolist(), teacher.x.tolist(), teacher.xd.tolist()
        e_xy2 = (x0 - t0 - age * v0) ** 2 + (x1 - t1 - age * v1) ** 2
        e_f2 = (f_z - float(teacher.f_h[2])) ** 2
        self._sq_all[0] += e_xy2
        self._sq_all[1] += e_f2
        self._n_all += 1
        if now - self._disturbed_at > RECOVERY_S:
            self._sq[0] += e_xy2
            self._sq[1] += e_f2
            self._n += 1

    def summary(self) -> dict:
        n, n_all = self._n, self._n_all
        return {
            "xy_rmse_m": rms(self._sq[0], n),
            "force_rmse_n": rms(self._sq[1], n),
            "samples": n,
            "xy_rmse_all_m": rms(self._sq_all[0], n_all),
            "force_rmse_all_n": rms(self._sq_all[1], n_all),
            "disturbed_fraction": 1.0 - n / n_all if n_all else None,
        }
