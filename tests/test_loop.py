"""The fixed-rate loop: absolute deadlines, overrun statistics and the catch-up policy, on a fake
clock (no wall-clock assertion anywhere)."""

from __future__ import annotations

import pytest

from common.loop import LoopConfig, RateLoop


class FakeClock:
    """Monotonic time that only moves when slept through or when a tick 'works'."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += max(s, 0.0) + 50e-6  # the OS wakes us a little late, as it does


class Station:
    def __init__(self, clock: FakeClock, work_s: float = 200e-6) -> None:
        self.clock = clock
        self.work_s = work_s
        self.ticks = 0
        self.coasted = 0
        self.braked = 0
        self.stall_at: dict[int, float] = {}

    def tick(self) -> None:
        self.clock.now += self.stall_at.pop(self.ticks, 0.0) + self.work_s
        self.ticks += 1

    def coast(self, n: int, braked: int = 0) -> None:
        self.coasted += n
        self.braked += braked


def make(rate=1000.0, catchup_ms=10.0, work_s=200e-6):
    clock = FakeClock()
    loop = RateLoop(LoopConfig(rate, catchup_ms), clock=clock, sleep=clock.sleep)
    return clock, loop, Station(clock, work_s)


def test_deadlines_are_absolute_and_never_drift():
    clock, loop, station = make()
    loop.start()
    t0 = clock.now
    for _ in range(5000):
        loop.run_once(station)
    # 5000 ticks end within one period of t0 + 5 s despite 50 µs of wake-up slack every tick
    assert clock.now - t0 == pytest.approx(5.0, abs=1e-3)
    assert loop.stats.ticks == 5000 and loop.stats.overruns == 0 and loop.stats.skipped == 0
    assert loop.stats.summary()["median_tick_ms"] == pytest.approx(0.2)


def test_short_hiccups_are_caught_up_by_running_ticks_back_to_back():
    clock, loop, station = make(catchup_ms=10.0)
    station.stall_at = {100: 0.005}  # a 5 ms stall inside tick 100
    loop.start()
    t0 = clock.now
    for _ in range(1000):
        loop.run_once(station)
    assert station.ticks == 1000 and station.coasted == 0
    assert loop.stats.overruns >= 4  # the ticks after the stall started late ...
    # tick 101 was due 1 ms after tick 100, which started 50 µs late and took 5.2 ms
    assert loop.stats.max_lag_ms == pytest.approx(4.25, abs=0.01)
    assert clock.now - t0 == pytest.approx(1.0, abs=1e-3)  # ... and the loop caught up


def test_long_stalls_skip_control_ticks_and_keep_simulated_time_on_wall_time():
    clock, loop, station = make(catchup_ms=10.0)
    station.stall_at = {200: 0.060}  # the VM freezes the process for 60 ms
    loop.start()
    t0 = clock.now
    for _ in range(900):
        loop.run_once(station)
    s = loop.stats
    # the world advanced through the stall: 5 ms under the last command, then braked
    assert station.coasted + station.braked == s.skipped > 50
    assert station.coasted == 5 and station.braked == s.braked == s.skipped - 5
    assert s.ticks == s.control_ticks + s.skipped
    # simulated time (ticks) equals the elapsed wall time: nothing lags behind afterwards
    assert loop.sim_time_s == pytest.approx(clock.now - t0, abs=2e-3)
    assert loop.lag_s() < 1e-3
    assert s.max_stall_ms > 59.0  # the stall is reported as it was suffered ...
    assert s.max_lag_ms < 1.1  # ... and simulated time was put back on wall time at once
    summary = s.summary()
    assert summary["on_time_fraction"] < 1.0
    assert summary["skipped"] == s.skipped


def test_restart_stats_counts_only_from_then_on():
    clock, loop, station = make()
    loop.start()
    for _ in range(10):
        loop.run_once(station)
    loop.restart_stats()
    for _ in range(20):
        loop.run_once(station)
    assert loop.stats.ticks == 20


@pytest.mark.parametrize("kw", [{"rate_hz": 0.0}, {"rate_hz": 1e6}, {"catchup_ms": -1.0}])
def test_bad_loop_config_is_refused(kw):
    with pytest.raises(ValueError):
        LoopConfig(**kw)


def test_a_loop_that_cannot_keep_up_says_so(caplog):
    clock, loop, station = make(work_s=1.3e-3)  # every tick takes longer than its period
    loop.start()
    with caplog.at_level("WARNING", logger="teleteach.loop"):
        for _ in range(3000):
            loop.run_once(station)
    assert loop.stats.summary()["slow_seconds"] >= 2
    warnings = [r for r in caplog.records if "cannot keep up" in r.getMessage()]
    assert len(warnings) == 1  # said once, not every second (warn_every_s = 10 s)
    assert "started on time" in warnings[0].getMessage()


def test_a_loop_on_time_never_warns(caplog):
    clock, loop, station = make(work_s=0.3e-3)
    loop.start()
    with caplog.at_level("WARNING", logger="teleteach.loop"):
        for _ in range(3000):
            loop.run_once(station)
    assert loop.stats.summary()["slow_seconds"] == 0
    assert not [r for r in caplog.records if "cannot keep up" in r.getMessage()]
