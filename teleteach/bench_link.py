"""The link security's cost: the message frame's HMAC per message (``hmac_seal_open_us``) and
the round trip over mutual TLS with the access control against plain TCP, same payload, same
run (``tls_rtt_over_tcp``)."""

from __future__ import annotations

import secrets
import tempfile
import time
from pathlib import Path

import numpy as np

from common.linkauth import OVERHEAD, Opener, Sealer, direction_key
from common.messages import MessageLimits, TeacherState, encode
from common.netutil import free_tcp_port, loopback_endpoint
from common.pki import PkiConfig, write_pki
from common.receiver import Receiver
from teleteach.runtime import realtime_os


def _payloads(n: int) -> list[bytes]:
    x = np.array([0.45, 0.01, 0.2])
    return [encode(TeacherState(i, 1e-3 * i, x, x, x)) for i in range(n)]


def hmac_seal_open_us(n: int = 20_000, batches: int = 5) -> dict:
    """µs per message to seal and to open (tag check and replay state) a real TeacherState
    payload, and to decode and validate it (``Receiver.accept``), in the same batches: the
    median over ``batches`` batches of ``n`` messages each; ``ratio``: seal + open over
    decode + validate."""
    key = direction_key(secrets.token_bytes(32), "bench", "teacher")
    payloads = _payloads(n)
    times: dict[str, list[float]] = {"seal": [], "open": [], "decode_validate": []}
    clock = time.perf_counter
    for _ in range(batches):
        sealer, opener = Sealer(key), Opener(key)
        receiver = Receiver("teacher", MessageLimits(max_age_s=None))
        t0 = clock()
        frames = [sealer.seal(p) for p in payloads]
        t1 = clock()
        opened = [opener.open(f) for f in frames]
        t2 = clock()
        for i, p in enumerate(opened):
            receiver.accept(p, 1e-3 * i)
        t3 = clock()
        for name, dt in (("seal", t1 - t0), ("open", t2 - t1), ("decode_validate", t3 - t2)):
            times[name].append(1e6 * dt / n)
    out = {name: float(np.median(v)) for name, v in times.items()}
    return {
        **out,
        "total": out["seal"] + out["open"],
        "ratio": (out["seal"] + out["open"]) / out["decode_validate"],
        "overhead_bytes": OVERHEAD,
        "payload_bytes": len(payloads[0]),
    }


def tls_rtt_over_tcp(n: int = 2000, chunks: int = 4) -> dict:
    """Round trips (µs) of the same framed payload with an echo process over ``tcp/`` and over
    ``tls/`` (mutual TLS and both sides' access control, a fresh PKI), interleaved in
    ``chunks`` so that neither mode runs on a colder machine; ``ratio``: TLS median over TCP."""
    from teleteach.zenoh_echo import measure_rtt

    frame = Sealer(direction_key(None, "bench", "teacher")).seal(_payloads(1)[0])
    tcp, tls = [], []
    with tempfile.TemporaryDirectory() as tmp, realtime_os(0, low_latency=True):
        pki = Path(tmp) / "pki"
        write_pki(pki, PkiConfig(days=1))
        for _ in range(chunks):
            port = free_tcp_port()
            tcp.append(measure_rtt(loopback_endpoint(port), frame, n // chunks, 100))
            port = free_tcp_port()
            ep = loopback_endpoint(port, "tls")
            tls.append(measure_rtt(ep, frame, n // chunks, 100, tls=str(pki)))
    t, s = np.concatenate(tcp), np.concatenate(tls)
    stats = {
        name: {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}
        for name, x in (("tcp", t), ("tls", s))
    }
    return {**stats, "ratio": stats["tls"]["median"] / stats["tcp"]["median"], "n": len(t)}
