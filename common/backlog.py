"""Which arrivals are backlog: messages that waited in a queue far longer than the link's usual
delay (a stalled receiver's ring, a partition's TCP backlog), so their state is history.

Pure: ages and receiver times are passed in. The usual delay is the least of the median ages of
the last few windows of arrivals (``window_s`` of receiver time each; a window without arrivals
is not kept, so a partition does not push the delay before it out). A constant link delay (a
long route, netem) is therefore not backlog, a burst of old messages is, and a delay that rises
for good is adopted once ``windows`` windows have seen it.
"""

from __future__ import annotations

import math

WINDOW_S = 0.25  # receiver time per window of arrivals
WINDOWS = 8  # windows kept: a lasting change of delay is adopted after 2 s of arrivals


class BacklogFilter:
    """``is_backlog(age_s, now_s)``: the message is older than the usual delay plus ``act_on_s``.

    Until a first window has closed, the freshest arrival so far stands for the usual delay,
    from the second receiver time on: the first drain (a queue filled while the station was
    starting) has nothing to compare with, and only its newest message is acted upon.
    """

    def __init__(self, act_on_s: float, window_s: float = WINDOW_S, windows: int = WINDOWS):
        if not (math.isfinite(act_on_s) and act_on_s > 0.0):
            raise ValueError(f"act_on_s must be a finite number > 0 s, got {act_on_s!r}")
        if not (math.isfinite(window_s) and window_s > 0.0) or windows < 1:
            raise ValueError(f"window_s must be > 0 and windows >= 1, got {window_s}, {windows}")
        self.act_on_s = act_on_s
        self.window_s = window_s
        self.windows = windows
        self._medians: list[float] = []  # of the closed windows, oldest first
        self._ages: list[float] = []  # of the open window
        self._window_end = -math.inf
        self.usual_s: float | None = None  # the usual delay, s (None until a window closed)
        self._first_now: float | None = None  # receiver time of the first arrival
        self._freshest = math.inf  # least age seen before a window closed
        self.reference_s = math.inf  # the delay the last arrival was compared with, s

    def is_backlog(self, age_s: float, now_s: float) -> bool:
        """Record one arrival of age ``age_s`` at receiver time ``now_s``; whether it is backlog."""
        if now_s >= self._window_end:
            self._close(now_s)
        usual = self.usual_s
        if usual is None:
            if self._first_now is None:
                self._first_now = now_s
            first = now_s == self._first_now
            usual = math.inf if first else self._freshest
            self._freshest = min(self._freshest, age_s)
            if first:  # a start-up queue, not the link's usual delay
                return False
        self._ages.append(age_s)
        self.reference_s = usual
        return age_s - usual > self.act_on_s

    def _close(self, now_s: float) -> None:
        ages = self._ages
        if ages:
            ages.sort()
            n = len(ages)
            median = ages[n // 2] if n % 2 else 0.5 * (ages[n // 2 - 1] + ages[n // 2])
            self._medians.append(median)
            del self._medians[: -self.windows]
            self.usual_s = min(self._medians)
            self._ages = []
        self._window_end = now_s + self.window_s
