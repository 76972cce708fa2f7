"""Learning through stalls: a station stops now and then for 10-100 ms, as the machine's host
stops a process (the real-time loop then runs 5 ms under the last torque and brakes the rest,
as here). What the arms do while the braked one catches up with the hand is not learned, and
the student learns the paper's S1 from the demonstration between the stalls of both stations,
each on its own seeded schedule, takes over and reproduces it hands-off. In process, on
simulated time: a stalled station misses its ticks while the other runs on."""

from __future__ import annotations

import numpy as np
import pytest

from student_station.config import StudentConfig
from teleteach.results import skills_from_trace
from tests.test_teleop_inproc import Pair, only_s1

pytestmark = pytest.mark.slow

ZOH_TICKS = 5  # LoopConfig.zoh_max_ms at 1 kHz


def run_with_stalls(pair: Pair, seconds: float, rng, every_s=(1.5, 4.5), length_ms=(10, 100)):
    """Lockstep for ``seconds``; each station stalls for ``length_ms`` every ``every_s``
    (uniform ranges), then coasts the ticks it missed as :class:`common.loop.RateLoop` does.
    Returns the ticks each station missed."""
    stations = [pair.teacher, pair.student]
    n = int(round(seconds * 1000))
    next_stall = [int(1000 * rng.uniform(*every_s)) for _ in stations]
    resume, missed = [0, 0], [0, 0]
    for k in range(n):
        for j, station in enumerate(stations):
            if k < resume[j]:
                continue
            if station.k < k:  # back from a stall
                gap = k - station.k
                station.coast(min(gap, ZOH_TICKS), gap - min(gap, ZOH_TICKS))
            elif k >= next_stall[j]:
                length = int(rng.uniform(*length_ms))
                resume[j] = k + length
                missed[j] += length
                next_stall[j] = resume[j] + int(1000 * rng.uniform(*every_s))
                continue
            station.tick()
        pair.bus.flush()
    return missed


@pytest.fixture(scope="module")
def stalled_run(paper):
    scenario = only_s1(paper)
    pair = Pair(scenario, StudentConfig())
    missed = run_with_stalls(pair, scenario.duration_s, np.random.default_rng(1))
    assert min(missed) > 0.01 * 1000 * scenario.duration_s  # each station about 2% of the run
    trace, t0 = pair.student.trace.arrays(), pair.teacher.scenario_t0_clock
    skill = skills_from_trace(scenario, trace, t0)[0]
    return pair, missed, skill


def test_the_skill_is_learned_between_the_stalls(stalled_run):
    _, _, skill = stalled_run
    # measured: taken over after 6.8 cycles, Ω 0.07% off, 5.5 mm (learning on through the
    # catch-ups: Ω 0.6% off, 7.2 cycles), each held to 1.5× (Ω: or 0.2 points)
    assert skill["cycles_to_learn"] is not None and skill["cycles_to_learn"] < 1.5 * 6.78, skill
    assert skill["omega_error"] < 0.002, skill
    assert skill["motion_rmse_m"] < 1.5 * 0.0055, skill
    assert skill["eta_min_hands_off"] > 0.9, skill


def learner_state(pair: Pair) -> np.ndarray:
    learner = pair.student.reference.learner
    return np.concatenate((learner.rls.W.ravel(), learner.afo.alpha[:, 0], [learner.Omega]))


@pytest.mark.parametrize(
    ("who", "ticks", "hold_s"),
    [
        ("teacher", 60, 0.19),  # the teacher's braked arm catches up 60 ms (11 mm) behind
        ("student", 60, 0.19),  # the student's
        ("teacher", 150, 0.69),  # past the peer timeout: the coupling ramps in for 0.5 s
    ],
)
def test_nothing_is_learned_while_the_arms_catch_up_after_a_stall(paper, who, ticks, hold_s):
    pair = Pair(only_s1(paper), StudentConfig())
    pair.run(6.0)  # the learner busy with S1
    stalled = pair.teacher if who == "teacher" else pair.student
    other = pair.student if who == "teacher" else pair.teacher
    for _ in range(ticks):  # the other runs on
        other.tick()
        pair.bus.flush()
    stalled.coast(ZOH_TICKS, ticks - ZOH_TICKS)
    pair.run(0.003)  # the teacher's first state after its stall reaches the student
    before = learner_state(pair)
    pair.run(hold_s)
    assert np.array_equal(learner_state(pair), before)
    pair.run(0.1)  # then the demonstration is learned again
    assert not np.array_equal(learner_state(pair), before)


def test_no_arm_is_held_through_the_stalls(stalled_run):
    pair, _, _ = stalled_run
    for station in (pair.student, pair.teacher):
        held = {k: c for k, c in station.safety.summary().items() if k != "torque" and c["count"]}
        assert not held, (station.role, held)


def test_the_handle_keeps_to_the_tool_through_frequent_stalls(paper):
    # stalls of 80-150 ms every 0.5-1.5 s (about 10% of the time; many past the peer timeout):
    # the student often ramps its coupling in, rendering less than the hand presses. The
    # handle's floor keeps it within 2 cm of the tool's last known height (measured 20.5 mm;
    # 18.7-29.8 on seeds 0-2) and no limit is crossed; without it the handle sank 9 cm under the
    # hand's press (36-96 mm on seeds 0-2), out of the teacher's workspace, and the student,
    # following it back in, pressed 56 N: a force-limit hold
    pair = Pair(only_s1(paper), StudentConfig())
    run_with_stalls(pair, 20.0, np.random.default_rng(3), (0.5, 1.5), (80, 150))
    te = pair.teacher.trace.arrays()
    coupled = te["present"] > 0
    depth = te["x_s"][coupled, 2] - te["x"][coupled, 2]
    assert depth.max() < 1.5 * 0.0205, depth.max()
    for station in (pair.student, pair.teacher):
        held = {k: c for k, c in station.safety.summary().items() if k != "torque" and c["count"]}
        assert not held, (station.role, held)
