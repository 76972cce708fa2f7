"""Fixed-rate control loop on the monotonic clock, with absolute deadlines.

Catch-up policy. Tick k is due at ``t0 + k·period``; deadlines never drift. A tick that starts
late runs at once, without sleeping, so short hiccups are absorbed by running the next ticks
back to back. If the loop falls more than ``catchup_ms`` behind (the VM stalls a process for tens
of ms at times), the missed *control* ticks are not replayed: the simulated world is advanced
through them, and they are counted as ``skipped``: under the last command (zero-order hold, as a
real robot's plant keeps moving when its controller misses cycles) for at most ``zoh_max_ms``,
then with the arm braked (gravity compensated, its joints held where they stopped: a robot whose
commands stop coming stops, as libfranka's does), counted as ``braked``. So the station's
simulated time never lags wall time by more than ``catchup_ms`` plus one tick, no arm runs on a
torque more than ``zoh_max_ms`` stale, and every skipped tick is reported. A loop that keeps
falling behind says so (a warning at most every ``warn_every_s``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

_log = logging.getLogger("teleteach.loop")


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 1000.0
    catchup_ms: float = 10.0  # beyond this lag, missed control ticks are skipped (world under ZOH)
    zoh_max_ms: float = 5.0  # skipped ticks run the last torque this long at most, then brake
    warn_on_time: float = 0.9  # warn when fewer ticks than this started on time in a second
    warn_every_s: float = 10.0
    # Real-time mode asks the OS for SCHED_FIFO at this priority for the control thread and
    # holds /dev/cpu_dma_latency at 0, as a real robot's control loop would (best effort: both
    # need privileges; what was granted is reported). 0 keeps the default scheduler.
    rt_priority: int = 40

    def __post_init__(self) -> None:
        if not 0 <= self.rt_priority <= 99:
            raise ValueError(f"rt_priority must be in [0, 99], got {self.rt_priority}")
        if not 1.0 <= self.rate_hz <= 10000.0:
            raise ValueError(f"rate_hz must be in [1, 10000], got {self.rate_hz}")
        if not 0.0 <= self.catchup_ms <= 1000.0:
            raise ValueError(f"catchup_ms must be in [0, 1000] ms, got {self.catchup_ms}")
        if not 0.0 <= self.zoh_max_ms <= 100.0:
            raise ValueError(f"zoh_max_ms must be in [0, 100] ms, got {self.zoh_max_ms}")
        if not 0.0 <= self.warn_on_time <= 1.0:
            raise ValueError(f"warn_on_time must be in [0, 1], got {self.warn_on_time}")
        if not self.warn_every_s > 0.0:
            raise ValueError(f"warn_every_s must be > 0 s, got {self.warn_every_s}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


class Steppable(Protocol):
    def tick(self) -> None:
        """One control tick: sense, receive, control, send, advance the world by one period."""

    def coast(self, n: int, braked: int = 0) -> None:
        """Advance the world by ``n`` periods under the last command, then ``braked`` more with
        the arm braked (no control, no messages)."""


class LoopStats:
    """Tick counts, start lateness and work time of a loop. Bounded memory (reservoir of work
    times for the percentile, a running maximum of lag)."""

    _RESERVOIR = 200_000

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz
        self.reset()

    def reset(self) -> None:
        self.ticks = 0  # periods the world advanced (control ticks + skipped)
        self.control_ticks = 0
        self.skipped = 0
        self.braked = 0  # skipped ticks run with the arm braked (the last torque too stale)
        self.overruns = 0  # control ticks that started more than one period after their deadline
        self.slow_seconds = 0  # seconds in which fewer ticks than warn_on_time were on time
        self.max_lag_ms = 0.0  # simulated time behind wall time once the policy has acted
        self.max_stall_ms = 0.0  # longest lateness found at a tick start (a stall suffered)
        self.wall_s = 0.0
        self._work = np.zeros(self._RESERVOIR)
        self._n_work = 0

    def record(self, lateness_s: float, work_s: float, period_s: float) -> None:
        """A control tick that started ``lateness_s`` after its deadline."""
        self.ticks += 1
        self.control_ticks += 1
        if lateness_s > period_s:
            self.overruns += 1
        self.max_lag_ms = max(self.max_lag_ms, 1e3 * lateness_s)
        self.max_stall_ms = max(self.max_stall_ms, 1e3 * lateness_s)
        self._work[self._n_work % self._RESERVOIR] = work_s
        self._n_work += 1

    def record_skip(self, n: int, stall_s: float, braked: int = 0) -> None:
        """``n`` periods coasted through after a stall that left the loop ``stall_s`` late
        (``braked`` of them with the arm braked)."""
        self.ticks += n
        self.skipped += n
        self.braked += braked
        self.max_stall_ms = max(self.max_stall_ms, 1e3 * stall_s)

    def work_ms(self) -> np.ndarray:
        return 1e3 * self._work[: min(self._n_work, self._RESERVOIR)]

    def summary(self) -> dict:
        work = self.work_ms()
        on_time = self.control_ticks - self.overruns
        return {
            "rate_hz": self.rate_hz,
            "ticks": self.ticks,
            "control_ticks": self.control_ticks,
            "skipped": self.skipped,
            "braked": self.braked,
            "overruns": self.overruns,
            "on_time_fraction": on_time / self.ticks if self.ticks else 0.0,
            "slow_seconds": self.slow_seconds,
            "max_lag_ms": self.max_lag_ms,
            "max_stall_ms": self.max_stall_ms,
            "median_tick_ms": float(np.median(work)) if work.size else 0.0,
            "p99_tick_ms": float(np.percentile(work, 99)) if work.size else 0.0,
            "wall_s": self.wall_s,
        }


class RateLoop:
    """Paces a :class:`Steppable` at ``cfg.rate_hz`` in real time. Clock and sleep are injected
    so the policy is testable with a fake clock."""

    def __init__(
        self,
        cfg: LoopConfig,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.cfg = cfg
        self.clock = clock
        self.sleep = sleep
        self.stats = LoopStats(cfg.rate_hz)
        self._second_late = self._second_n = 0
        self._warned_at = float("-inf")
        self._t0 = 0.0
        self._k = 0
        self._started = False

    def start(self) -> None:
        self._t0 = self.clock()
        self._k = 0
        self._started = True
        self.stats.reset()

    def restart_stats(self) -> None:
        """Start counting afresh from now on (e.g. once the peer is there), deadlines unchanged."""
        self.stats.reset()
        self._stats_t0 = self.clock()

    def run_once(self, station: Steppable) -> None:
        """Wait for the next deadline and run one tick (or skip, by the catch-up policy)."""
        period = self.cfg.period_s
        deadline = self._t0 + self._k * period
        now = self.clock()
        if now < deadline:
            self.sleep(deadline - now)
            now = self.clock()
        lateness = now - deadline
        if lateness > 1e-3 * self.cfg.catchup_ms:
            n = int(lateness / period)  # whole periods missed; the current one is run below
            zoh = min(n, round(1e-3 * self.cfg.zoh_max_ms / period))
            station.coast(zoh, n - zoh)
            self.stats.record_skip(n, lateness, n - zoh)
            self._k += n
            deadline = self._t0 + self._k * period
            lateness = now - deadline
        station.tick()
        self.stats.record(lateness, self.clock() - now, period)
        self._k += 1
        self._watch(lateness > period)

    def _watch(self, late: bool) -> None:
        """Count late ticks in windows of a second's worth (``rate_hz``); warn (rate-limited)
        when too many of a window were late."""
        self._second_late += late
        self._second_n += 1
        if self._second_n < self.cfg.rate_hz:
            return
        on_time = 1.0 - self._second_late / self._second_n
        self._second_late = self._second_n = 0
        if on_time < self.cfg.warn_on_time:
            self.stats.slow_seconds += 1
            now = self.clock()
            if now - self._warned_at >= self.cfg.warn_every_s:
                self._warned_at = now
                _log.warning(
                    "the control loop cannot keep up: %.0f%% of its last %d ticks started on "
                    "time (%d ticks braked through stalls so far); the machine is too loaded or "
                    "too slow for this rate",
                    100.0 * on_time,
                    round(self.cfg.rate_hz),
                    self.stats.braked,
                )

    def run(self, station: Steppable, should_stop: Callable[[], bool]) -> LoopStats:
        """Run until ``should_stop()``; deadlines count from :meth:`start` (called here if it
        was not)."""
        if not self._started:
            self.start()
        self._stats_t0 = self.clock()
        while not should_stop():
            self.run_once(station)
        self.stats.wall_s = self.clock() - self._stats_t0
        return self.stats

    @property
    def sim_time_s(self) -> float:
        """Simulated time elapsed since start (ticks × period)."""
        return self._k * self.cfg.period_s

    def lag_s(self) -> float:
        """How far simulated time is behind wall time right now."""
        return (self.clock() - self._t0) - self.sim_time_s


class SectionTimer:
    """Per-section time of each tick (physics, dynamics, control, messaging, …), bounded memory.

    ``start()`` at the top of a tick, ``lap(i)`` after each section (laps of the same section in
    one tick add up), ``end()`` at the bottom.
    """

    def __init__(
        self,
        names: tuple[str, ...],
        capacity: int = 100_000,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.names = names
        self.capacity = capacity
        self.clock = clock
        self._buf = np.zeros((capacity, len(names)))
        self._laps = [0.0] * len(names)  # this tick's, in plain floats (a lap costs 0.2 µs)
        self._n = 0
        self._t = 0.0

    def start(self) -> None:
        self._laps = [0.0] * len(self.names)
        self._t = self.clock()

    def lap(self, section: int) -> None:
        t = self.clock()
        self._laps[section] += t - self._t
        self._t = t

    def end(self) -> None:
        self._buf[self._n % self.capacity] = self._laps
        self._n += 1

    def summary_us(self) -> dict[str, dict[str, float]]:
        n = min(self._n, self.capacity)
        out = {}
        for i, name in enumerate(self.names):
            x = 1e6 * self._buf[:n, i]
            out[name] = {
                "median": float(np.median(x)) if n else 0.0,
                "p99": float(np.percentile(x, 99)) if n else 0.0,
            }
        return out
