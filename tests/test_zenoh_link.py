"""The Zenoh link between real processes on loopback (never a mock)."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from common.errors import TransportError
from common.netutil import free_tcp_port, loopback_endpoint
from common.transport import state_key
from common.zenoh_link import ZenohConfig, ZenohTransport, open_session
from teleteach.zenoh_echo import EchoProcess, measure_rtt

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parent.parent
N = 200
# This VM stalls threads for milliseconds: with zenoh's default 1 ms, a stalled sender drops a
# message now and then (congestion control DROP, by design). The ordering test waits longer.
PATIENT_US = 50_000

# The student station in a child process: a 1 kHz loop sending its own N payloads, one a tick,
# and echoing every teacher payload it drains.
STUDENT = """
import sys, time
from common.zenoh_link import ZenohConfig, ZenohTransport
endpoint, session, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
cfg = ZenohConfig(connect=(endpoint,), max_block_us=int(sys.argv[4]))
with ZenohTransport("student", session, cfg) as link:
    if not link.wait_for_peer(10.0):
        sys.exit("no teacher")
    print("ready", flush=True)
    sent, echoed, deadline = 0, 0, time.monotonic() + 10.0
    while (sent < n or echoed < n) and time.monotonic() < deadline:
        if sent < n:
            link.publish(b"s%d|" % sent + bytes(sent))
            sent += 1
        for payload in link.drain():
            link.publish(payload)
            echoed += 1
        time.sleep(0.001)
    print(f"echoed {echoed} send_errors {link.send_errors}", flush=True)
    sys.stdin.read()
"""


def _readline(proc: subprocess.Popen, timeout_s: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    return proc.stdout.readline().strip() if ready else ""


def _start_student(endpoint: str, session: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", STUDENT, endpoint, session, str(N), str(PATIENT_US)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env,
    )  # fmt: skip
    return proc


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=5)


@pytest.fixture
def endpoint() -> str:
    return loopback_endpoint(free_tcp_port())


# --- configuration -------------------------------------------------------------------------------


def test_bad_mode_names_the_choices():
    with pytest.raises(
        ValueError, match=r"zenoh.mode must be one of \('peer', 'client', 'router'\)"
    ):
        ZenohConfig(mode="broker", listen=("tcp/127.0.0.1:7447",))


@pytest.mark.parametrize("bad", ["127.0.0.1:7447", "tcp:127.0.0.1:7447", "tcp/", ""])
def test_bad_endpoint_is_named(bad):
    with pytest.raises(ValueError, match=r"zenoh.connect: .* <proto>/<address>"):
        ZenohConfig(connect=(bad,))


def test_endpoints_must_be_a_tuple_not_a_string():
    with pytest.raises(ValueError, match="zenoh.listen must be a tuple"):
        ZenohConfig(listen="tcp/127.0.0.1:7447")


def test_a_session_that_can_meet_no_one_is_refused():
    with pytest.raises(ValueError, match="listen or a connect endpoint"):
        ZenohConfig()
    with pytest.raises(ValueError, match="client cannot listen"):
        ZenohConfig(mode="client", listen=("tcp/127.0.0.1:7447",))


def test_from_dict_reads_toml_lists_and_rejects_unknown_keys():
    cfg = ZenohConfig.from_dict({"mode": "client", "connect": ["tcp/10.0.0.2:7447"]})
    assert cfg.connect == ("tcp/10.0.0.2:7447",) and cfg.mode == "client"
    with pytest.raises(ValueError, match=r"unknown zenoh config key\(s\) \['lisen'\].*'listen'"):
        ZenohConfig.from_dict({"lisen": ["tcp/127.0.0.1:7447"]})
    with pytest.raises(ValueError, match="zenoh.priority must be one of"):
        ZenohConfig.from_dict({"listen": ["tcp/127.0.0.1:7447"], "priority": "urgent"})


def test_bad_session_name_is_refused(endpoint):
    with pytest.raises(ValueError, match="session name must be one key chunk"):
        ZenohTransport("teacher", "a/b", ZenohConfig(listen=(endpoint,)))


# --- real sessions between real processes ---------------------------------------------------------


def test_port_taken_raises_transport_error_naming_it(endpoint):
    with ZenohTransport("teacher", "busy", ZenohConfig(listen=(endpoint,))):
        with pytest.raises(TransportError, match=f"{endpoint}.*Address already in use"):
            open_session(ZenohConfig(listen=(endpoint,)))


def test_payloads_both_ways_arrive_in_order_unchanged(endpoint):
    cfg = ZenohConfig(listen=(endpoint,), max_block_us=PATIENT_US)
    with ZenohTransport("teacher", "order", cfg) as teacher:
        student = _start_student(endpoint, "order")
        try:
            assert teacher.wait_for_peer(10.0)
            assert _readline(student, 10.0) == "ready"
            sent = [b"t%d|" % i + bytes(range(i % 256)) for i in range(N)]
            got: list[bytes] = []
            deadline = time.monotonic() + 10.0
            i = 0
            while len(got) < 2 * N and time.monotonic() < deadline:  # a 1 kHz station loop
                if i < N:
                    teacher.publish(sent[i])
                    i += 1
                got += teacher.drain()
                time.sleep(0.001)
            assert _readline(student, 10.0) == f"echoed {N} send_errors 0"
        finally:
            _stop(student)
        own = [p for p in got if p.startswith(b"s")]
        echoed = [p for p in got if p.startswith(b"t")]
        assert own == [b"s%d|" % i + bytes(i) for i in range(N)]  # student -> teacher
        assert echoed == sent  # teacher -> student -> teacher
        assert teacher.send_errors == 0


def test_liveliness_follows_a_killed_and_restarted_peer(endpoint):
    with ZenohTransport("teacher", "alive", ZenohConfig(listen=(endpoint,))) as teacher:
        assert teacher.peer_token_alive() is False
        assert teacher.wait_for_peer(0.05) is False
        args = ["--connect", endpoint, "--sub", state_key("alive", "teacher")]
        args += ["--pub", state_key("alive", "student")]
        for attempt in range(2):
            echo = EchoProcess(args)
            try:
                t0 = time.perf_counter()
                assert teacher.wait_for_peer(10.0)
                print(f"peer seen {1e3 * (time.perf_counter() - t0):.1f} ms after 'ready'")
                assert teacher.peer_token_alive()
            finally:
                echo.kill()  # SIGKILL: nothing is undeclared by the peer
            t_kill = time.perf_counter()
            deadline = t_kill + 5.0
            while teacher.peer_token_alive() and time.perf_counter() < deadline:
                time.sleep(0.001)
            gone_ms = 1e3 * (time.perf_counter() - t_kill)
            print(f"attempt {attempt}: peer gone detected {gone_ms:.1f} ms after SIGKILL")
            assert not teacher.peer_token_alive(), "peer token still alive 5 s after SIGKILL"


def test_publish_after_close_is_counted_not_raised(endpoint):
    link = ZenohTransport("student", "closed", ZenohConfig(listen=(endpoint,)))
    link.close()
    link.publish(b"late")
    assert link.send_errors == 1
    assert link.drain() == []
    link.close()  # idempotent


def test_measure_rtt_returns_positive_finite_samples(endpoint):
    samples = measure_rtt(endpoint, b"x" * 128, n=300, warmup=30)
    assert samples.shape == (300,)
    assert np.all(np.isfinite(samples)) and np.all(samples > 0)
    p50, p99 = np.percentile(samples, [50, 99])
    print(f"loopback RTT median {p50:.0f} us, p99 {p99:.0f} us")


def test_measure_rtt_applies_encode_and_decode_each_round_trip():
    decoded: list[int] = []
    samples = measure_rtt(
        loopback_endpoint(free_tcp_port()),
        b"",
        n=50,
        warmup=5,
        encode=lambda i: i.to_bytes(4, "little"),
        decode=lambda b: decoded.append(int.from_bytes(b, "little")),
    )
    assert samples.shape == (50,) and np.all(samples > 0)
    assert decoded == list(range(55))
