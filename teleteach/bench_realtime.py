"""The benchmarks that need real processes and real time: the project's message path over
Zenoh against bare Zenoh, late ticks of the two stations against bare loops, and the demo with a
CPU-bound process competing for one core (``loaded_demo``)."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from common.loop import LoopConfig, RateLoop
from common.messages import MessageLimits, TeacherState, encode
from common.netutil import free_tcp_port, loopback_endpoint
from common.receiver import Receiver
from teleteach.demo import station_command
from teleteach.runtime import realtime_os


def _stats(samples_us) -> dict:
    x = np.asarray(samples_us, dtype=float)
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}


def rtt(n: int = 2000) -> dict:
    """Round trip of the project's message path (encode, seal → Zenoh → echo → open, decode +
    validate) against a bare Zenoh ping-pong of the same payload size, same QoS, same run."""
    from common.linkauth import Opener, Sealer, direction_key
    from teleteach.zenoh_echo import measure_rtt

    limits = MessageLimits(max_age_s=None)
    receiver = Receiver("teacher", limits)
    x = np.array([0.45, 0.01, 0.2])
    key = direction_key(None, "bench", "teacher")
    sealer, opener = Sealer(key), Opener(key)

    seq = itertools.count()

    def make(_: int) -> bytes:  # a fresh, valid message each round trip
        return sealer.seal(encode(TeacherState(next(seq), time.time(), x, x, x)))

    payload = make(0)
    bare, project = [], []
    # Interleaved chunks, with the CPUs kept out of deep idle states as the stations keep them,
    # so that neither path is measured on a colder machine than the other.
    with realtime_os(0, low_latency=True):
        for _ in range(4):
            bare.append(measure_rtt(loopback_endpoint(free_tcp_port()), payload, n // 4, 100))
            project.append(
                measure_rtt(
                    loopback_endpoint(free_tcp_port()),
                    payload,
                    n // 4,
                    100,
                    encode=make,
                    decode=lambda b: receiver.accept(opener.open(b), time.time()),
                )
            )
    p, b = _stats(np.concatenate(project)), _stats(np.concatenate(bare))
    if receiver.rejected or receiver.accepted < n:
        raise RuntimeError(f"RTT bench: the project path rejected messages: {receiver.stats()}")
    return {
        "project": p,
        "bare_zenoh": b,
        "ratio": p["median"] / b["median"],
        "payload_bytes": len(payload),
    }


class _Idle:
    def tick(self) -> None:
        pass

    def coast(self, n: int, braked: int = 0) -> None:
        pass


def bare_loop_misses(seconds: float) -> float:
    """Fraction of late ticks of a no-work 1 kHz loop (run in a child process by the bench)."""
    loop = RateLoop(LoopConfig())
    loop.start()
    end = loop.clock() + seconds
    with realtime_os(LoopConfig().rt_priority):
        stats = loop.run(_Idle(), lambda: loop.clock() >= end)
    return stats.overruns / max(stats.control_ticks, 1)


def deadline_misses(scenario_path, seconds: float) -> dict:
    """Late-tick fraction of the two stations over Zenoh against a pair of bare 1 kHz loops
    (two processes doing no work), measured one after the other in the same run."""
    code = (
        f"from teleteach.bench_realtime import bare_loop_misses; print(bare_loop_misses({seconds}))"
    )
    pair = [
        subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    bare = [float(p.communicate()[0].strip().splitlines()[-1]) for p in pair]
    with tempfile.TemporaryDirectory() as tmp:
        endpoint, session = loopback_endpoint(free_tcp_port()), f"bench-{uuid.uuid4().hex[:8]}"
        procs = [
            subprocess.Popen(
                station_command(
                    role,
                    session,
                    endpoint,
                    seconds,
                    Path(tmp),
                    scenario_path if role == "teacher" else None,
                ),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for role in ("student", "teacher")
        ]
        for p in procs:
            p.wait(timeout=120 + seconds)
        loops = [
            json.loads((Path(tmp) / f"{r}.json").read_text())["loop"]
            for r in ("student", "teacher")
        ]
    late = sum(lp["overruns"] + lp["skipped"] for lp in loops)
    return {
        "project": late / sum(lp["ticks"] for lp in loops),
        "bare_loop": float(np.mean(bare)),
        "station_loops": loops,
    }


def _hog(seconds: float, core: int) -> None:
    """Busy-loop on one core for ``seconds`` (the competing load of :func:`loaded_demo`)."""
    os.sched_setaffinity(0, {core})
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        for i in range(10_000):
            x += i


def loaded_demo(scenario, scenario_path, seconds: float | None, rt_priority: int = 0) -> dict:
    """``teleteach demo`` (two station processes over Zenoh, dashboard saved to a file, as
    shipped) while a CPU-bound process busy-loops on core 0 for the whole run. The stations
    run with ``rt_priority`` (default 0: the ordinary scheduler, as for a user without
    real-time rights, where the load really competes). On-time fraction per station and the
    skills learned."""
    from rich.console import Console

    from teleteach.demo import run_demo

    duration = scenario.duration_s if seconds is None else min(seconds, scenario.duration_s)
    code = f"from teleteach.bench_realtime import _hog; _hog({duration + 30.0}, 0)"
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "loop.toml"
        cfg.write_text(f"[loop]\nrt_priority = {rt_priority}\n")
        hog = subprocess.Popen([sys.executable, "-c", code])
        try:
            results = run_demo(
                scenario_path,
                scenario,
                f"loaded-{uuid.uuid4().hex[:8]}",
                None,
                duration,
                Path(tmp) / "run",
                cfg,
                Console(quiet=True),
                progress=False,
                rerun=f"save:{Path(tmp) / 'run' / 'dashboard.rrd'}",
            )
        finally:
            hog.kill()
            hog.wait()
    loops = {r: results["loop"][r] for r in ("teacher", "student")}
    return {
        "sim_s": duration,
        "rt_priority": rt_priority,
        "on_time": {r: loops[r]["on_time_fraction"] for r in ("teacher", "student")},
        "median_tick_ms": {r: loops[r]["median_tick_ms"] for r in ("teacher", "student")},
        "braked": {r: loops[r].get("braked", 0) for r in ("teacher", "student")},
        "skills_learned": sum(bool(s["learned"]) for s in results["skills"]),
        "skills": len(results["skills"]),
        "diverged": results["passivity"]["diverged"],
    }
