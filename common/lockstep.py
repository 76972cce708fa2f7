"""Lockstep runner: both stations stepped on simulated time in one process.

Each round ticks every station once, then flushes the bus, so each direction carries one tick of
latency whatever the stepping order. Deterministic for a given seed; as fast as the CPU allows.
Each station's tick cost is recorded in its :class:`common.loop.LoopStats` (nothing is ever late:
there are no deadlines).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from common.loop import LoopStats, Steppable


def run_lockstep(
    stations: Sequence[Steppable],
    flush: Callable[[], None],
    n_ticks: int,
    stats: Sequence[LoopStats],
    on_tick: Callable[[int], None] | None = None,
) -> None:
    if len(stats) != len(stations):
        raise ValueError(f"one LoopStats per station: {len(stats)} for {len(stations)}")
    clock = time.perf_counter
    for k in range(n_ticks):
        for station, st in zip(stations, stats, strict=True):
            t0 = clock()
            station.tick()
            st.record(0.0, clock() - t0, 1.0)
        flush()
        if on_tick is not None:
            on_tick(k)
