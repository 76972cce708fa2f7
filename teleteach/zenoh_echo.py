"""A tiny Zenoh echo peer for tests and the round-trip benchmark.

    python -m teleteach.zenoh_echo (--listen EP | --connect EP) --sub KEY --pub KEY
                                   [--alive KEY] [--raw] [--tls DIR --session S]

It republishes every payload received on ``--sub`` unchanged on ``--pub`` (from the subscriber's
callback: a put that drops on congestion does not block). It holds a liveliness token on
``--alive``, by default the pub key's sibling ``alive`` (``teleteach/S/student/state`` gives
``teleteach/S/student/alive``, the project's :func:`common.transport.alive_key`), so an echo
publishing a station's state key looks like that station to a :class:`ZenohTransport`.
It prints one line ``ready`` once its subscriber, publisher and token are declared, then runs
until SIGTERM, SIGINT or the end of its stdin (so keep its stdin a pipe). ``--raw`` publishes
with zenoh's default QoS (priority ``data``, not express) instead of the project's. ``--tls``
gives it the student's certificate and access control in session ``--session``.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from common.errors import TeleteachError, TransportError
from common.transport import alive_key, state_key
from common.zenoh_link import (
    FifoReceiver,
    PeerWatch,
    ZenohConfig,
    declare_publisher,
    declare_token,
    open_session,
    subscribe_bytes,
)

_IMPORT_ROOT = Path(__file__).resolve().parent.parent


def sibling_alive_key(pub_key: str) -> str:
    """The default token key: the pub key with its last chunk replaced by ``alive``."""
    head, sep, _ = pub_key.rpartition("/")
    return f"{head}/alive" if sep else f"{pub_key}/alive"


def qos(cfg: ZenohConfig, raw: bool) -> ZenohConfig:
    """``cfg`` with zenoh's default QoS if ``raw``, else unchanged."""
    return replace(cfg, priority="data", express=False) if raw else cfg


def run_echo(
    cfg: ZenohConfig, sub_key: str, pub_key: str, alive: str, session_name: str | None = None
) -> None:
    """Echo ``sub_key`` onto ``pub_key`` until SIGTERM, SIGINT or the end of stdin (with
    ``cfg.tls``, as the student of ``session_name``)."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    session = open_session(cfg, "student", session_name)
    sub = None
    try:
        pub = declare_publisher(session, pub_key, cfg)
        sub = subscribe_bytes(session, sub_key, pub.put)
        _token = declare_token(session, alive)  # kept: a dropped token is undeclared
        print("ready", flush=True)
        sys.stdin.buffer.read()
    except KeyboardInterrupt:
        pass
    finally:
        if sub is not None:
            sub.undeclare()  # no callback may put once the session closes
        session.close()


class EchoProcess:
    """``python -m teleteach.zenoh_echo`` as a child process, started and waited on until ready."""

    def __init__(self, args: list[str], ready_timeout_s: float = 10.0) -> None:
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(
                filter(None, [str(_IMPORT_ROOT), os.environ.get("PYTHONPATH")])
            ),
        }
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleteach.zenoh_echo", *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
            text=True,
        )
        ready, _, _ = select.select([self.proc.stdout], [], [], ready_timeout_s)
        line = self.proc.stdout.readline() if ready else ""
        if line.strip() != "ready":
            self.kill()
            err = self.proc.stderr.read().strip()
            raise TransportError(
                f"zenoh echo {args} not ready within {ready_timeout_s} s "
                f"(said {line.strip()!r}, stderr: {err[-500:]!r})"
            )

    def stop(self, timeout_s: float = 5.0) -> None:
        """Close its stdin and wait for a clean exit (kill it if it does not come)."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.kill()
        self._reap()

    def kill(self) -> None:
        """SIGKILL: the process vanishes without undeclaring anything."""
        if self.proc.poll() is None:
            self.proc.kill()
        self._reap()

    def _reap(self) -> None:
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            stream.close()

    def __enter__(self) -> EchoProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def measure_rtt(
    endpoint_listen: str,
    payload: bytes,
    n: int,
    warmup: int,
    *,
    encode: Callable[[int], bytes] | None = None,
    decode: Callable[[bytes], object] | None = None,
    raw: bool = False,
    timeout_s: float = 5.0,
    tls: str = "",
) -> np.ndarray:
    """Round-trip times (µs) of ``n`` ping-pongs with an echo process listening on the endpoint.

    Each round trip encodes (``encode(i)``, or takes ``payload``), sends, blocks on the reply and
    applies ``decode`` to it, all inside the timed span; ``warmup`` round trips run first and are
    dropped. A reply that is not the message just sent (a stale probe) is skipped. A watchdog
    closes the session if no reply comes for ``timeout_s``, so this never hangs. With ``tls``
    (a ``teleteach certs`` folder; a ``tls/`` endpoint), this end is the teacher, the echo the
    student, each with its certificate and access control.
    """
    if n < 1 or warmup < 0:
        raise ValueError(f"need n >= 1 and warmup >= 0, got n={n}, warmup={warmup}")
    session_name = f"rtt{os.getpid()}"
    ping, pong = state_key(session_name, "teacher"), state_key(session_name, "student")
    args = ["--listen", endpoint_listen, "--sub", ping, "--pub", pong] + (["--raw"] if raw else [])
    args += ["--tls", tls, "--session", session_name] if tls else []
    cfg = qos(ZenohConfig(connect=(endpoint_listen,), tls=tls), raw)
    samples_us = np.empty(n)
    with EchoProcess(args):
        session = open_session(cfg, "teacher", session_name)
        last_progress = [time.monotonic()]
        done = threading.Event()

        def watchdog() -> None:
            while not done.wait(timeout_s / 4):
                if time.monotonic() - last_progress[0] > timeout_s:
                    session.close()  # releases the blocked recv()
                    return

        threading.Thread(target=watchdog, name="rtt-watchdog", daemon=True).start()
        try:
            replies = FifoReceiver(session, pong)
            pub = declare_publisher(session, ping, cfg)
            echo = PeerWatch(session, alive_key(session_name, "student"))
            if not echo.wait(timeout_s):
                raise TransportError(f"no echo token seen on {endpoint_listen} in {timeout_s} s")
            _first_echo(pub.put, replies, timeout_s)
            for i in range(warmup + n):
                msg = payload if encode is None else None
                dt_us = _ping_pong(pub.put, replies, i, msg, encode, decode, timeout_s)
                last_progress[0] = time.monotonic()
                if i >= warmup:
                    samples_us[i - warmup] = dt_us
        finally:
            done.set()
            session.close()
    return samples_us


def _ping_pong(put, replies: FifoReceiver, i: int, msg, encode, decode, timeout_s: float) -> float:
    """One timed round trip (µs): encode (message ``i``, or send ``msg``), send, wait for the
    echo of this very message, decode it."""
    t0 = time.perf_counter_ns()
    if msg is None:
        msg = encode(i)
    put(msg)
    try:
        while (reply := replies.recv()) != msg:
            pass
    except TransportError:
        raise TransportError(f"no echo reply within {timeout_s} s") from None
    if decode is not None:
        decode(reply)
    return (time.perf_counter_ns() - t0) / 1e3


def _first_echo(put: Callable[[bytes], None], replies: FifoReceiver, timeout_s: float) -> None:
    """Probe until one echo comes back (bounded): both directions are then routed."""
    probe = b"\x00teleteach-echo-probe"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        put(probe)
        retry_at = time.monotonic() + 0.1
        while time.monotonic() < retry_at:
            if replies.try_recv() == probe:
                return
            time.sleep(0.001)
    raise TransportError(f"the echo never answered within {timeout_s} s")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        prog="python -m teleteach.zenoh_echo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--listen", action="append", default=[], help="endpoint to listen on")
    p.add_argument("--connect", action="append", default=[], help="endpoint to connect to")
    p.add_argument("--sub", required=True, help="key expression to echo from")
    p.add_argument("--pub", required=True, help="key expression to echo onto")
    p.add_argument("--alive", help="liveliness token key (default: the pub key's sibling 'alive')")
    p.add_argument("--raw", action="store_true", help="zenoh's default QoS, not the project's")
    p.add_argument("--tls", default="", help="teleteach certs folder: the student's TLS and ACL")
    p.add_argument("--session", help="session name of the access control (with --tls)")
    a = p.parse_args(argv)
    try:
        cfg = ZenohConfig(listen=tuple(a.listen), connect=tuple(a.connect), tls=a.tls)
        cfg = qos(cfg, a.raw)
    except ValueError as e:
        p.error(str(e))
    try:
        run_echo(cfg, a.sub, a.pub, a.alive or sibling_alive_key(a.pub), a.session)
    except TeleteachError as e:
        sys.exit(f"zenoh_echo: {e}")


if __name__ == "__main__":
    main()
