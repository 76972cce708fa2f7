"""Faults survived, with real processes on loopback: a silent partition and a reset link (through
:class:`tests.tcp_proxy.TcpProxy`), a stalled station (SIGSTOP/SIGCONT), a killed student
restarted with ``--resume``, a router restarted under two client stations."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from common.netutil import free_tcp_port, loopback_endpoint
from common.zenoh_link import ZenohConfig, ZenohTransport, to_zenoh_config
from student_station.learner import LearnerConfig, SkillLearner
from student_station.skill_file import save_skill
from tests.fault_procs import (
    SCENARIO,
    around,
    events,
    kill_all,
    load,
    pair_through_proxy,
    rmse_xy,
    router,
    station,
    station_args,
)
from tests.synthetic import demonstration
from tests.tcp_proxy import TcpProxy
from tests.test_zenoh_stations import session_name

integration = pytest.mark.integration


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "faults.toml"
    path.write_text(SCENARIO.format(demo=20.0))
    return path


# --- the link's configuration ------------------------------------------------------------------


def test_the_lease_and_its_keep_alive_reach_zenoh_and_are_validated():
    zcfg = to_zenoh_config(ZenohConfig(listen=("tcp/127.0.0.1:7447",), lease_ms=1500))
    assert json.loads(zcfg.get_json("transport/link/tx/lease")) == 1500
    assert json.loads(zcfg.get_json("transport/link/tx/keep_alive")) == 4  # every lease/4
    assert ZenohConfig(listen=("tcp/127.0.0.1:7447",)).lease_ms == 1000
    with pytest.raises(ValueError, match=r"zenoh.lease_ms must be an integer in \[100, 600000\]"):
        ZenohConfig(listen=("tcp/127.0.0.1:7447",), lease_ms=50)
    assert ZenohConfig(mode="router", listen=("tcp/127.0.0.1:7447",)).mode == "router"


# --- a silent partition: the lease ------------------------------------------------------------


def _wait(cond, timeout_s: float, step_s: float = 0.002) -> float | None:
    """Monotonic time at which ``cond()`` first held, or None after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return time.monotonic()
        time.sleep(step_s)
    return None


@integration
def test_a_silent_partition_is_seen_within_the_lease_and_the_link_comes_back():
    port, session = free_tcp_port(), session_name()
    student = ZenohTransport("student", session, ZenohConfig(listen=(loopback_endpoint(port),)))
    proxy = TcpProxy(port)
    teacher = ZenohTransport("teacher", session, ZenohConfig(connect=(proxy.endpoint,)))
    try:
        assert student.wait_for_peer(10.0) and teacher.wait_for_peer(10.0)
        proxy.pause()  # no FIN, no RST: only the missing keep-alives tell
        t0 = time.monotonic()
        seen = [_wait(lambda s=s: not s.peer_token_alive(), 3.0) for s in (student, teacher)]
        assert None not in seen, "a partition went unnoticed by the lease"
        detect = [t - t0 for t in seen]
        # a keep-alive every 250 ms, the link closed after 1 s without one
        assert all(0.7 <= d <= 1.5 for d in detect), detect
        proxy.resume()
        t1 = time.monotonic()
        back = _wait(lambda: student.peer_token_alive() and teacher.peer_token_alive(), 5.0)
        assert back is not None, "the link did not come back after the partition healed"
        student.drain()
        got = _wait(lambda: teacher.publish(b"after") or b"after" in student.drain(), 3.0, 0.01)
        assert got is not None
        print(f"partition seen after {[round(1e3 * d) for d in detect]} ms; back after "
              f"{1e3 * (back - t1):.0f} ms")  # fmt: skip
    finally:
        teacher.close()
        student.close()
        proxy.close()


# --- two stations through the proxy: a reset link and a stalled station ------------------------


@integration
def test_a_reset_link_is_seen_at_once_and_the_stations_go_on(tmp_path, scenario):
    proxy, student, teacher, out_s, out_t = pair_through_proxy(
        tmp_path, scenario, ["eta=0.0", "learn=false"]
    )
    try:
        t_start = time.time()
        student.wait_for("teacher present", timeout=60)
        print(f"stations up after {time.time() - t_start:.1f} s")
        time.sleep(1.0)  # teleoperating (the scenario, not a synchronisation)
        proxy.reset()
        t_reset = time.time()
        student.wait_for("teacher lost", timeout=5)
        time.sleep(0.5)  # refused for half a second, then the teacher's retries get through
        proxy.resume()
        t_heal = time.time()
        student.wait_for("teacher present", timeout=10)
        time.sleep(1.5)
        teacher.stop()
        student.stop()
    finally:
        kill_all(student, teacher)
        proxy.close()
    report, trace = load(out_s, "student")
    lost, back = around(events(report), t_reset)
    assert lost - t_reset <= 0.150
    assert 0.0 < back - t_heal <= 1.5
    assert rmse_xy(trace, back + 0.6, back + 1.4) < 5e-3  # teleoperation went on
    assert not report["bounds"]["diverged"]
    print(f"reset seen after {1e3 * (lost - t_reset):.0f} ms, coupled again "
          f"{1e3 * (back - t_heal):.0f} ms after the heal")  # fmt: skip


@integration
@pytest.mark.parametrize("stall_s", [0.5, 2.0])
def test_a_stalled_teacher_leaves_no_backlog_acted_upon(tmp_path, scenario, stall_s):
    proxy, student, teacher, out_s, out_t = pair_through_proxy(tmp_path, scenario)
    try:
        student.wait_for("teacher present", timeout=60)
        time.sleep(1.0)
        teacher.p.send_signal(signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(stall_s)
        teacher.p.send_signal(signal.SIGCONT)
        t_cont = time.time()
        student.wait_for("teacher present", timeout=10)
        time.sleep(1.5)
        teacher.stop()
        student.stop()
    finally:
        kill_all(student, teacher)
        proxy.close()
    s_report, s_trace = load(out_s, "student")
    t_report, _ = load(out_t, "teacher")
    lost, back = around(events(s_report), t_stop)
    assert lost - t_stop <= 0.150
    assert back >= t_cont - 0.011
    t_net = t_report["network"]
    if stall_s < 1e-3 * ZenohConfig.lease_ms:
        # the link outlived the stall: TCP delivers the student's messages queued meanwhile,
        # hundreds of ms old at once; they are dropped and counted
        assert t_net["backlog"] > 0
    # (a stall beyond the lease: the student's zenoh closes the link, which takes its backlog
    # with it; what of it still arrives is counted as backlog or stale)
    # the stalled teacher coasted through its missed ticks (no message sent for them) instead
    # of running them as control ticks, each of which publishes once: no flood after a stall
    loop = t_report["loop"]
    assert loop["skipped"] >= 0.8 * stall_s * loop["rate_hz"]
    assert loop["control_ticks"] <= (loop["wall_s"] - 0.8 * stall_s) * loop["rate_hz"]
    # at the student: the coupling ramps in again from 0, η is not raised by the pause
    t, w, eta = s_trace["t_clock"], s_trace["coupling"], s_trace["eta"]
    ramp = (t >= back) & (t <= back + 0.5)
    assert w[(t > lost + 0.01) & (t < back)].max() == 0.0
    assert w[ramp][0] < 0.1 and w[(t > back + 0.6) & (t < back + 1.0)].min() == 1.0
    before = eta[t < t_stop].max() if (t < t_stop).any() else 0.0
    assert eta[(t >= t_stop) & (t <= back + 0.5)].max() <= before + 1e-3
    assert not s_report["bounds"]["diverged"] and not t_report["bounds"]["diverged"]
    print(f"stall {stall_s} s: lost after {1e3 * (lost - t_stop):.0f} ms, present "
          f"{1e3 * (back - t_cont):.0f} ms after SIGCONT; teacher backlog {t_net['backlog']}, "
          f"stale {t_net['late']}, max accepted delay {t_net['max_delay_ms']:.0f} ms, skipped "
          f"{loop['skipped']}, student backlog {s_report['network']['backlog']}")  # fmt: skip


@integration
def test_a_stalled_student_drops_its_backlog_and_does_not_raise_eta(tmp_path, scenario):
    proxy, student, teacher, out_s, out_t = pair_through_proxy(tmp_path, scenario)
    try:
        student.wait_for("teacher present", timeout=60)
        time.sleep(1.0)
        student.p.send_signal(signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(0.5)
        student.p.send_signal(signal.SIGCONT)
        time.sleep(2.0)
        teacher.stop()
        student.stop()
    finally:
        kill_all(student, teacher)
        proxy.close()
    s_report, s_trace = load(out_s, "student")
    t_report, _ = load(out_t, "teacher")
    t_lost, _ = around(events(t_report), t_stop)
    assert t_lost - t_stop <= 0.150
    # the teacher's messages queued while the student was stopped are dropped and counted
    assert s_report["network"]["backlog"] > 0
    assert s_report["loop"]["skipped"] >= 0.4 * s_report["loop"]["rate_hz"]
    t, eta = s_trace["t_clock"], s_trace["eta"]
    before = eta[t < t_stop].max() if (t < t_stop).any() else 0.0
    assert eta[(t >= t_stop) & (t <= t_stop + 0.5 + 0.2)].max() <= before + 1e-3
    assert not s_report["bounds"]["diverged"] and not t_report["bounds"]["diverged"]
    print(f"student stall 0.5 s: teacher lost it after {1e3 * (t_lost - t_stop):.0f} ms; "
          f"student backlog {s_report['network']['backlog']}, stale {s_report['network']['late']}, "
          f"max force {s_report['bounds']['max_force_n']:.0f} N")  # fmt: skip


# --- a killed student restarted with --resume -------------------------------------------------


@pytest.fixture(scope="module")
def skills_dir(tmp_path_factory) -> tuple[Path, float]:
    """A skill library holding S1 learned from a clean demonstration, saved last, and an older
    skill of another frequency."""
    folder = tmp_path_factory.mktemp("skills")
    omega = 2.4
    t, x, f = demonstration("circle", omega, 6 * 2 * math.pi / omega, np.random.default_rng(2))
    learner = SkillLearner(LearnerConfig(), 0.001)
    for i in range(len(t)):
        learner.step(x[i], f[i], 0.0, 0.001)
    skill = learner.skill()
    old = save_skill(folder / "S0-t010.0s.msgpack", dataclasses.replace(skill, omega=3.3))
    os.utime(old, (time.time() - 60.0, time.time() - 60.0))
    save_skill(folder / "S1-t020.0s.msgpack", skill)
    return folder, skill.omega


@integration
def test_a_killed_student_resumes_its_last_skill_and_takes_over(tmp_path, skills_dir):
    folder, omega = skills_dir
    scn = tmp_path / "hands_off.toml"
    scn.write_text(SCENARIO.format(demo=1.5))  # approach 1 s, then hands off
    port, session = free_tcp_port(), session_name()
    endpoint, out_s, out_t = loopback_endpoint(port), tmp_path / "s", tmp_path / "t"
    resume = ["--skills", str(folder), "--resume"]
    first = second = teacher = None
    try:
        first = station(
            "student", station_args(session, tmp_path / "s0", "--listen", endpoint, *resume)
        )
        first.wait_for("resuming from", timeout=30)
        teacher = station(
            "teacher", station_args(session, out_t, "--connect", endpoint, "--scenario", str(scn))
        )
        first.wait_for("teacher present", timeout=60)
        time.sleep(1.5)
        first.p.send_signal(signal.SIGKILL)
        t_kill = time.time()
        first.p.wait(timeout=10)
        second = station("student", station_args(session, out_s, "--listen", endpoint, *resume))
        second.wait_for("teacher present", timeout=60)
        time.sleep(3.0)
        second.stop()
        teacher.stop()
    finally:
        kill_all(first, second, teacher)
    assert any("S1-t020.0s" in line for line in second.log)
    report, trace = load(out_s, "student")
    back = events(report)[0][1]
    t, w, eta = trace["t_clock"], trace["coupling"], trace["eta"]
    # takes over: fully coupled with η ≥ 0.9, running the resumed skill (its x-y on the
    # reference within 1 cm), held for half a second
    err = np.linalg.norm(trace["x"][:, :2] - trace["x_ref"][:, :2], axis=1)
    ok = (t >= back) & (w * eta >= 0.9) & (err < 0.01)
    rows = max(1, round(0.5 / float(np.median(np.diff(t)))))
    run = np.convolve(ok.astype(float), np.ones(rows), "valid") >= rows
    assert run.any(), "the restarted student never took over"
    t_over = t[np.argmax(run)]
    assert t_over - back <= 2.0
    assert trace["omega"][t >= t_over] == pytest.approx(omega, rel=0.02)  # not the older skill
    assert not report["bounds"]["diverged"]
    t_lost, _ = around(events(json.loads((out_t / "teacher.json").read_text())), t_kill)
    assert t_lost - t_kill <= 0.150  # the teacher saw the student die
    seen, over = 1e3 * (t_lost - t_kill), 1e3 * (t_over - back)
    print(f"teacher saw the kill after {seen:.0f} ms; the student took over {over:.0f} ms after "
          "the teacher's first message")  # fmt: skip


# --- a router restarted under two client stations -------------------------------------------


@integration
def test_client_stations_reconnect_to_a_restarted_router(tmp_path, scenario):
    port, session = free_tcp_port(), session_name()
    endpoint = loopback_endpoint(port)
    config = tmp_path / "client.toml"
    config.write_text('[zenoh]\nmode = "client"\n')  # the router's endpoint from --connect
    out_s, out_t = tmp_path / "s", tmp_path / "t"
    common = ["--config", str(config), "--connect", endpoint]
    router_1 = router_2 = student = teacher = None
    try:
        router_1 = router(endpoint)  # first: a client whose router is not up exits at once
        router_1.wait_for("router: listening", timeout=60)
        args = ["--session", session, "--out", str(out_s), "--duration", "60", *common]
        student = station("student", [*args, "--set", "eta=0.0", "--set", "learn=false"])
        args = ["--session", session, "--out", str(out_t), "--duration", "60", *common]
        teacher = station("teacher", [*args, "--scenario", str(scenario)])
        student.wait_for("teacher present", timeout=60)
        time.sleep(1.0)
        router_1.p.kill()
        t_kill = time.time()
        router_1.p.wait(timeout=10)
        student.wait_for("teacher lost", timeout=5)
        time.sleep(0.5)
        t_spawn = time.time()
        router_2 = router(endpoint, light=True)
        router_2.wait_for("router: listening", timeout=30)
        t_up = time.time()
        student.wait_for("teacher present", timeout=10)
        time.sleep(1.5)
        teacher.stop()
        student.stop()
    finally:
        kill_all(student, teacher, router_1, router_2)
    report, trace = load(out_s, "student")
    lost, back = around(events(report), t_kill)
    assert lost - t_kill <= 0.150
    # the clients' retries (every 100 ms) find the new router as soon as it listens, which is
    # before it reports so
    assert t_spawn < back <= t_up + 1.5
    # coupled again (the restart takes seconds here: the teacher's handle has gone its own way
    # meanwhile, so tracking is not the figure; the reset test checks it after a short outage)
    t, w = trace["t_clock"], trace["coupling"]
    assert w[(t > back + 0.6) & (t < back + 1.0)].min() == 1.0
    assert not report["bounds"]["diverged"]
    print(f"router kill seen after {1e3 * (lost - t_kill):.0f} ms, outage {back - lost:.1f} s, "
          f"coupled again "
          f"{back - t_spawn:.2f} s after the new router was spawned ({t_up - t_spawn:.2f} s "
          "until it reported listening)")  # fmt: skip
