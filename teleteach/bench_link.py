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
from common.messages import TeacherState, encode
from common.netutil import free_tcp_port, loopback_endpoint
from common.pki import PkiConfig, write_pki
from teleteach.runtime import realtime_os


def _payloads(n: int) -> list[bytes]:
    x = np.array([0.45, 0.01, 0.2])
    return [encode(TeacherState(i, 1e-3 * i, x, x, x)) for i in range(n)]


def hmac_seal_open_us(n: int = 20_000, batches: int = 5) -> dict:
    """µs per message to seal and to open (tag check and replay state) a real TeacherState
    payload: the median over ``batches`` batches of ``n`` messages each."""
    key = direction_key(secrets.token_bytes(32), "bench", "teacher")
    payloads = _payloads(n)
    seal_us, open_us = [], []
    clock = time.perf_counter
    for _ in range(batches):
        sealer, opener = Sealer(key), Opener(key)
        t0 = clock()
        frames = [sealer.seal(p) for p in payloads]
        t1 = clock()
        for f in frames:
            opener.open(f)
        t2 = clock()
        seal_us.append(1e6 * (t1 - t0) / n)
        open_us.append(1e6 * (t2 - t1) / n)
    seal, opened = float(np.median(seal_us)), float(np.median(open_us))
    return {
        "seal": seal,
        "open": opened,
        "total": seal + opened,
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
