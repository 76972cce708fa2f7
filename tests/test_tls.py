"""``--tls``: two stations over mutual TLS with the access control by certificate name, against
a forger holding a valid certificate of another name; the configuration errors."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from common.errors import ConfigError, MessageError
from common.linkauth import LinkAuth
from common.netutil import free_tcp_port, loopback_endpoint
from common.pki import PkiConfig, load_ca, make_leaf, read_session_key, write_leaf, write_pki
from common.zenoh_link import ZenohConfig, ZenohTransport, to_zenoh_config
from teleteach.cli import app
from teleteach.demo import station_command
from teleteach.recording import read_recording

REPO = Path(__file__).resolve().parent.parent
DURATION_S = 3.0
FORGED_X = (0.2, 0.4, 0.6)  # m, far from anything the teacher does

# A process with a certificate of the session's CA that claims to be the teacher: it puts
# teacher states sealed with the real session key (so only the access control can stop them)
# and counts what it reads of the student's state, until its stdin closes (at most 60 s).
FORGER = """
import sys, threading, time
import numpy as np
from common.linkauth import LinkAuth
from common.messages import TeacherState, encode
from common.zenoh_link import ZenohConfig, ZenohTransport
endpoint, session, folder, mode = sys.argv[1:5]
x, zero = np.array([0.2, 0.4, 0.6]), np.zeros(3)
stop = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
cfg = ZenohConfig(mode=mode, connect=(endpoint,), tls=folder)
with ZenohTransport("teacher", session, cfg) as link:
    seal = LinkAuth("teacher", "student", session, link.session_key).sealer.seal
    read, k, peers, deadline = 0, 0, 0, time.monotonic() + 60.0
    while not stop.is_set() and time.monotonic() < deadline:
        link.publish(seal(encode(TeacherState(k, time.time(), x, zero, zero))))
        read += len(link.drain())
        if k % 100 == 0:  # whether the TLS link to the student (or the router) is up
            info = link._session.info
            peers = max(peers, len(list(info.peers_zid())) + len(list(info.routers_zid())))
        k += 1
        time.sleep(0.002)
    print(f"read {read} peers {peers} sent {k}", flush=True)
"""


def _impostor(folder: Path, pki: Path, cn: str) -> Path:
    """A ``--tls`` folder whose teacher certificate has the common name ``cn``."""
    folder.mkdir()
    for name in ("ca.pem", "session.key"):
        shutil.copy(pki / name, folder / name)
    write_leaf(folder, *make_leaf(cn, *load_ca(pki), days=1))
    (folder / f"{cn}.pem").rename(folder / "teacher.pem")
    (folder / f"{cn}.key").rename(folder / "teacher.key")
    return folder


def _start(cmd: list[str], log: Path, stdin=None) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    with log.open("w") as f:
        return subprocess.Popen(cmd, stdin=stdin, stdout=f, stderr=subprocess.STDOUT, env=env)


def _forger(
    endpoint: str, session: str, folder: Path, log: Path, mode: str = "peer"
) -> subprocess.Popen:
    cmd = [sys.executable, "-c", FORGER, endpoint, session, str(folder), mode]
    return _start(cmd, log, stdin=subprocess.PIPE)


def _finish(proc: subprocess.Popen, log: Path, timeout_s: float) -> str:
    code = proc.wait(timeout=timeout_s)
    text = log.read_text()
    assert code == 0, text
    return text


def _forger_result(proc: subprocess.Popen, log: Path) -> dict[str, int]:
    proc.stdin.close()
    words = _finish(proc, log, 20).split()
    return {k: int(words[words.index(k) + 1]) for k in ("read", "peers", "sent")}


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tls") / "pki"
    write_pki(out, PkiConfig(days=1))
    return out


@pytest.mark.integration
def test_tls_stations_run_and_a_forger_with_a_valid_certificate_gets_nothing(pki, tmp_path):
    endpoint = loopback_endpoint(free_tcp_port(), "tls")
    session = f"tls-{uuid.uuid4().hex[:8]}"
    forgers = {cn: _impostor(tmp_path / cn, pki, cn) for cn in ("mallory", "recorder")}
    procs: dict[str, subprocess.Popen] = {}
    logs = {name: tmp_path / f"{name}.log" for name in ("student", "teacher", *forgers)}
    tls = ["--tls", str(pki)]
    try:
        sets = ["eta=0.0", "learn=false"]  # plain bilateral teleoperation
        cmd = station_command(
            "student", session, endpoint, DURATION_S, tmp_path, None, None, sets, tls
        )
        procs["student"] = _start(cmd, logs["student"])
        for cn, folder in forgers.items():
            procs[cn] = _forger(endpoint, session, folder, logs[cn])
        cmd = station_command("teacher", session, endpoint, DURATION_S, tmp_path, extra=tls)
        procs["teacher"] = _start(cmd, logs["teacher"])
        _finish(procs["teacher"], logs["teacher"], 90)
        _finish(procs["student"], logs["student"], 30)
        got = {cn: _forger_result(procs[cn], logs[cn]) for cn in forgers}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
    report = json.loads((tmp_path / "student.json").read_text())
    net = report["network"]
    assert net["accepted"] > 0.5 * DURATION_S * 1000  # the real teacher's, over TLS
    assert (net["auth_failed"], net["replayed"], net["rejected"]) == (0, 0, 0)
    x_t = np.load(tmp_path / "student_trace.npz")["x_t"]
    assert np.linalg.norm(x_t - np.array(FORGED_X), axis=1).min() > 0.1  # never a forged state
    for cn in forgers:
        assert got[cn]["peers"] >= 1 and got[cn]["sent"] > 100, got  # connected, and put
    assert got["mallory"]["read"] == 0  # no subscription to the student's state for CN=mallory
    assert got["recorder"]["read"] > 100  # the recorder may read (and only read)


def _wait_line(log: Path, text: str, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)


@pytest.mark.integration
def test_tls_client_stations_meet_through_a_tls_router_that_refuses_a_forger(pki, tmp_path):
    # the router enforces the access control for its clients; the stations accept the router's
    # certificate name for what it relays, and the frames stay authenticated end to end (the
    # router holds no session.key)
    endpoint = loopback_endpoint(free_tcp_port(), "tls")
    session = f"tlsr-{uuid.uuid4().hex[:8]}"
    config = tmp_path / "client.toml"
    config.write_text('[zenoh]\nmode = "client"\n')
    logs = {name: tmp_path / f"{name}.log" for name in ("router", "student", "teacher", "mallory")}
    tls = ["--tls", str(pki)]
    procs: dict[str, subprocess.Popen] = {}
    try:
        cmd = [sys.executable, "-m", "teleteach.cli_link", "--listen", endpoint, *tls]
        procs["router"] = _start([*cmd, "--session", session], logs["router"])
        _wait_line(logs["router"], "router: listening", procs["router"], 60)
        mallory = _impostor(tmp_path / "mallory", pki, "mallory")
        procs["mallory"] = _forger(endpoint, session, mallory, logs["mallory"], "client")
        for role in ("student", "teacher"):
            cmd = [sys.executable, "-m", "teleteach", role, "--session", session, "--connect",
                   endpoint, "--config", str(config), "--duration", f"{DURATION_S}", "--out",
                   str(tmp_path), *tls]  # fmt: skip
            if role == "student":
                cmd += ["--set", "eta=0.0", "--set", "learn=false"]
            procs[role] = _start(cmd, logs[role])
        _finish(procs["teacher"], logs["teacher"], 90)
        _finish(procs["student"], logs["student"], 30)
        got = _forger_result(procs["mallory"], logs["mallory"])
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
    net = json.loads((tmp_path / "student.json").read_text())["network"]
    assert net["accepted"] > 0.5 * DURATION_S * 1000  # the teacher's, relayed by the router
    assert (net["auth_failed"], net["replayed"], net["rejected"]) == (0, 0, 0)
    x_t = np.load(tmp_path / "student_trace.npz")["x_t"]
    assert np.linalg.norm(x_t - np.array(FORGED_X), axis=1).min() > 0.1  # never a forged state
    assert got["peers"] >= 1 and got["sent"] > 100 and got["read"] == 0, got


@pytest.mark.integration
def test_a_tls_recorder_records_both_directions_and_replay_opens_them(pki, tmp_path):
    endpoint = loopback_endpoint(free_tcp_port(), "tls")
    session = f"tlsrec-{uuid.uuid4().hex[:8]}"
    logs = {name: tmp_path / f"{name}.log" for name in ("student", "teacher", "record")}
    rec_path, tls = tmp_path / "link.mcap", ["--tls", str(pki)]
    procs: dict[str, subprocess.Popen] = {}
    try:
        sets = ["eta=0.0", "learn=false"]
        cmd = station_command(
            "student", session, endpoint, DURATION_S, tmp_path, None, None, sets, tls
        )
        procs["student"] = _start(cmd, logs["student"])
        cmd = [sys.executable, "-m", "teleteach", "record", "--session", session, "--connect",
               endpoint, "--out", str(rec_path), *tls]  # fmt: skip
        procs["record"] = _start(cmd, logs["record"])
        _wait_line(logs["record"], "student present", procs["record"], 90)
        cmd = station_command("teacher", session, endpoint, DURATION_S, tmp_path, extra=tls)
        procs["teacher"] = _start(cmd, logs["teacher"])
        _finish(procs["teacher"], logs["teacher"], 90)
        _finish(procs["student"], logs["student"], 30)
        procs["record"].send_signal(signal.SIGTERM)
        _finish(procs["record"], logs["record"], 30)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
    rec = read_recording(rec_path)
    counts = {role: len(rec.messages[role]) for role in ("teacher", "student")}
    assert min(counts.values()) > 0.5 * DURATION_S * 1000, counts  # both directions, over TLS
    # the frames as they crossed the link: opened with the session's key they are all fresh
    # and authentic; with the wrong key (no session.key) every one is refused
    teacher = LinkAuth("student", "teacher", session, read_session_key(pki)).opener
    assert all(teacher.open(m.data) for m in rec.messages["teacher"])
    stranger = LinkAuth("student", "teacher", session, None).opener
    with pytest.raises(MessageError, match="auth_failed"):
        stranger.open(rec.messages["teacher"][0].data)


@pytest.mark.parametrize("role", ["student", "teacher"])
def test_a_tcp_endpoint_with_tls_exits_2_naming_it(pki, role):
    endpoint = loopback_endpoint(free_tcp_port())
    flag = "--listen" if role == "student" else "--connect"
    result = CliRunner().invoke(app, [role, flag, endpoint, "--tls", str(pki)])
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert f"{endpoint!r} is not a tls/ endpoint" in text


def test_tls_refuses_plain_endpoints_and_multicast(pki):
    with pytest.raises(ValueError, match=r"zenoh.connect: 'tcp/10.0.0.2:7447' is not a tls/"):
        ZenohConfig(connect=("tcp/10.0.0.2:7447",), tls=str(pki))
    with pytest.raises(ValueError, match="multicast_scouting"):
        ZenohConfig(listen=("tls/127.0.0.1:7447",), multicast_scouting=True, tls=str(pki))


@pytest.mark.parametrize("missing", ["ca.pem", "student.pem", "student.key", "session.key"])
def test_a_missing_tls_file_is_named(pki, tmp_path, missing):
    folder = tmp_path / "copy"
    shutil.copytree(pki, folder)
    (folder / missing).unlink()
    cfg = ZenohConfig(listen=(loopback_endpoint(free_tcp_port(), "tls"),), tls=str(folder))
    with pytest.raises(ConfigError, match=str(folder / missing)):
        ZenohTransport("student", "s1", cfg)


def test_tls_needs_the_role_and_session(pki):
    cfg = ZenohConfig(listen=("tls/127.0.0.1:7447",), tls=str(pki))
    with pytest.raises(ConfigError, match="role and session"):
        to_zenoh_config(cfg)
    with pytest.raises(ConfigError, match="role must be one of"):
        to_zenoh_config(cfg, "mallory", "s1")
    with pytest.raises(ConfigError, match="one key chunk"):
        to_zenoh_config(cfg, "student", "s1/*")  # would widen the access control's keys
