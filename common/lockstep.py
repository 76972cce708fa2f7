"""Lockstep runner: both stations stepped on simulated time in one process (SPEC §3).

Each round ticks every station once, then flushes the bus, so each direction carries one tick of
latency whatever the stepping order. Deterministic for a given seed; as fast as the CPU allows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from common.loop import Steppable


def run_lockstep(
    stations: Sequence[Steppable],
    flush: Callable[[], None],
    n_ticks: int,
    on_tick: Callable[[int], None] | None = None,
) -> None:
    for k in range(n_ticks):
        for station in stations:
            station.tick()
        flush()
        if on_tick is not None:
            on_tick(k)
