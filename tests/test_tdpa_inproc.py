"""TDPA matters: plain bilateral teleoperation (η = 0) of S1 over a delayed
channel, both stations in one process, with the passivity controllers off and on.

Measured (20 s of S1): the plain coupling at the default gains keeps its force swing at 4.5 N
(std, the demonstrated ±6 N) at 10 ms one way; at 20 ms it falls into a limit cycle that
generates energy (channel −14 J, swing 14 N); from 40 ms it runs away until the safety layer
holds the arms (it left the 200 N bound before there was one). With TDPA on:
swing 4.7 N at 50 ms, 5.0 N at 100 ms, bounded (max 53 N) at 350 ms. 100 ms is tested here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from netem.profile import parse_profile
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.experiment import inproc_results, with_tdpa
from teleteach.runtime import run_inproc
from tests.test_teleop_inproc import only_s1

DURATION_S = 15.0
# The channel's energy is read from the two stations' traces (100 Hz): a lossless channel on a
# fast link reads −6 mJ there, what one sample of the flows is worth.
CHANNEL_TOLERANCE_J = 0.02


def teleop_run(paper, delay_ms: float, tdpa: bool, duration_s=DURATION_S) -> tuple[dict, dict]:
    scenario = only_s1(paper)
    profile = parse_profile(f"delay={delay_ms}ms")
    student = with_tdpa(StudentConfig(eta=0.0, learn=False), tdpa)
    teacher = with_tdpa(TeacherConfig(), tdpa)
    run = run_inproc(scenario, teacher, student, duration_s, netem=profile, net_seed=0)
    results = inproc_results(run, scenario, 0, profile)
    results["student_bounds"] = run.student.report()["bounds"]
    return results, run.student.trace.arrays()


def results_bounds(results: dict) -> dict:
    """The student's own divergence figures (largest deviation and force)."""
    return results["student_bounds"]


def force_swing(trace: dict, t0: float, t1: float) -> float:
    """Standard deviation of the SR's normal force over [t0, t1) s."""
    t = np.asarray(trace["t"])
    fz = np.asarray(trace["f_ext"])[:, 2]
    return float(np.std(fz[(t >= t0) & (t < t1)]))


@pytest.mark.slow
def test_without_tdpa_a_100ms_channel_generates_energy_and_the_safety_layer_stops_it(paper):
    results, trace = teleop_run(paper, 100.0, tdpa=False)
    pas = results["passivity"]
    assert results["tdpa"] is False
    assert pas["min_channel_energy_j"] < -2.5  # the channel put out energy it never took in
    assert pas["dissipated_j"] == 0.0
    # the loop runs away until a limit of the student's arm is crossed; held there, the robot
    # rests, its contact force far from the 200 N it reached before the safety layer (the
    # operator's hand on the teacher's runaway handle still pulls up to 200 N: the teacher's
    # side is not bounded yet)
    student = results["safety"]["student"]
    assert sum(v["count"] for k, v in student.items() if k != "torque") >= 1
    bounds = results_bounds(results)
    # measured: 54.5 N, 0.10 m (the force reflex fires below the sponge's 60 N bottoming force)
    assert bounds["max_force_n"] < 1.5 * 54.5 and bounds["max_deviation_m"] < 0.3, bounds
    assert np.abs(trace["f_ext"]).max() < 100.0
    assert force_swing(trace, 10.0, DURATION_S) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("delay_ms", [100.0, 350.0])
def test_with_tdpa_the_same_channel_stays_passive_and_bounded(paper, delay_ms):
    duration = DURATION_S if delay_ms <= 100.0 else 2 * DURATION_S  # a slower cycle there
    results, trace = teleop_run(paper, delay_ms, tdpa=True, duration_s=duration)
    pas = results["passivity"]
    assert results["tdpa"] is True
    assert not pas["diverged"], pas
    # the channel, its two ends' flows taken at the same instant, never put out more energy
    # than it took in (a 10 ms trace sample's worth of rounding)
    assert pas["min_channel_energy_j"] >= -CHANNEL_TOLERANCE_J, pas
    assert pas["dissipated_j"] > 0.0  # the controllers did act
    # no growing oscillation: the second half swings no more than the first (+ 25%)
    half = duration / 2
    early, late = force_swing(trace, 0.0, half), force_swing(trace, half, duration)
    assert late <= 1.25 * early, (early, late)
    assert np.isfinite(np.asarray(trace["x"])).all()
    if delay_ms <= 100.0:
        # and the contact is rendered about as on a fast link (std 4.5 N, the demonstrated
        # ±6 N): the handle's delay damping keeps the contact mode damped
        assert late < 6.0, late
        assert results["teleop"]["force_rmse_all_n"] < 2.0


def test_the_delay_is_exact_in_simulated_time(paper):
    """A fixed delay adds exactly its ticks to the one-tick lockstep latency."""
    scenario = only_s1(paper)
    profile = parse_profile("delay=30ms")
    cfg = dataclasses.replace(StudentConfig(eta=0.0, learn=False))
    run = run_inproc(scenario, TeacherConfig(), cfg, 1.0, netem=profile, net_seed=0)
    for station in (run.teacher, run.student):
        stats = station.link.receiver.delay_stats()
        assert stats["mean_delay_ms"] == pytest.approx(31.0, abs=1e-6)
    assert run.student.link.stats()["impairment"]["delivered"] > 900


@pytest.mark.slow
def test_the_passivity_controllers_alone_keep_a_100ms_channel_bounded(paper):
    """Without the handle's delay damping the observers and controllers still keep the channel
    passive and the run bounded (the contact then rings more: that is what the damping is for)."""
    scenario = only_s1(paper)
    profile = parse_profile("delay=100ms")
    tdpa = dataclasses.replace(TeacherConfig().tdpa, enabled=True, delay_damping_n_m=0.0)
    teacher = dataclasses.replace(TeacherConfig(), tdpa=tdpa)
    student = with_tdpa(StudentConfig(eta=0.0, learn=False), True)
    run = run_inproc(scenario, teacher, student, DURATION_S, netem=profile, net_seed=0)
    results = inproc_results(run, scenario, 0, profile)
    pas = results["passivity"]
    assert not pas["diverged"], pas
    assert pas["teacher"]["delay_damping_ns_m"] == 0.0
    assert pas["min_channel_energy_j"] >= -CHANNEL_TOLERANCE_J, pas
    assert pas["dissipated_j"] > 1.0  # here the controllers carry the load
