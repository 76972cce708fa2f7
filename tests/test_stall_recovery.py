"""A student stalled mid-demonstration, in contact, comes back to teleoperation by itself: its
brakes keep the tool on the sponge, the teacher's handle does not sink under the operator's
press while nothing is rendered, and neither arm is left held. In process, the stall as the
real-time loop runs it (5 ms under the last torque, then braked) while the teacher runs on."""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_teleop_inproc import TELEOP, Pair, only_s1

STALL_AT_S, STALL_TICKS, ZOH_TICKS = 4.0, 300, 5


@pytest.fixture(scope="module")
def stalled(paper):
    pair = Pair(only_s1(paper), TELEOP)
    pair.run(STALL_AT_S)
    teacher, student, bus = pair.teacher, pair.student, pair.bus
    student.coast(ZOH_TICKS, STALL_TICKS - ZOH_TICKS)
    for _ in range(STALL_TICKS):
        teacher.tick()
        bus.flush()
    pair.run(4.0)
    return pair


def test_a_stalled_student_keeps_its_tool_on_the_sponge(stalled):
    st = stalled.student.trace.arrays()
    after = (st["t"] > STALL_AT_S) & (st["t"] < STALL_AT_S + 1.0)
    # pressing at least 4.8 N throughout: a joint-damped brake let the sponge lift the tool
    # off (0 N) and the handle sank away from it
    assert st["f_ext"][after, 2].max() < -3.0, st["f_ext"][after, 2].max()


def test_the_handle_does_not_sink_while_the_student_is_away(stalled):
    te = stalled.teacher.trace.arrays()
    st = stalled.student.trace.arrays()
    during = (te["t"] > STALL_AT_S) & (te["t"] < STALL_AT_S + 0.5)
    z_tool = np.interp(te["t"][during], st["t"], st["x"][:, 2])
    sink = float((z_tool - te["x"][during, 2]).max())
    # the operator presses up to 18 N with nothing rendered for 0.2 s: 1.2 cm on the hold
    # along the normal (3.6 cm on the compliant one it has across the table)
    assert sink < 0.02, sink


def test_teleoperation_resumes_after_the_stall(stalled):
    st = stalled.student.trace.arrays()
    late = st["t"] > STALL_AT_S + 1.5
    err = np.linalg.norm(st["x"][late, :2] - st["x_t"][late, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 5e-4  # following the handle again: 0.24 mm (99 mm held)
    # neither arm was held on the way (a torque clamped while catching up is only counted)
    for station in (stalled.student, stalled.teacher):
        held = {k: c for k, c in station.safety.summary().items() if k != "torque" and c["count"]}
        assert not held, (station.role, held)
