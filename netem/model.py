"""The impairment of one direction of the link: pure (no I/O, no clock of its own), seeded.

Each offered message goes through, in this order (a message out of one step skips the rest):

1. **Loss.** Bernoulli with rate ``loss``; or, with ``burst`` set, a simple Gilbert model (every
   message in the bad state is lost, none in the good state) with bad→good probability
   r = 1/burst and good→bad p = loss·r/(1 − loss): the stationary loss rate is ``loss`` and the
   mean run of consecutive losses ``burst``. The chain starts in the good state.
2. **Rate limit** (``rate_bps``). The link is a FIFO serialising 8·len(payload)/rate s per message:
   departure = max(now, link free) + serialisation. A message finding ``limit`` messages on the
   link (departure > now) is tail-dropped (``queue_drops``, apart from the random losses).
3. **Delay.** delivery = departure (or now) + delay + jitter. A physical FIFO link does not
   reorder, so the jitter is order-preserving: samples are drawn in blocks of ``K`` (normal
   N(0, jitter²), or uniform U(−jitter, +jitter)), each block sorted, the blocks used alternately
   ascending and descending. The delay thus wanders between its extremes (a triangle wave of
   period 2K messages, 0.5 s at 1 kHz) and its values are the drawn samples: the configured
   distribution, with no reordering. Where consecutive sorted values fall faster than the
   message gap, delivery = max(delivery, previous delivery) (``jitter_clamped``: 4% of the
   messages at 10 ms jitter and 1 kHz, which reads the jitter 3% high). A
   total delay below zero (normal tail, jitter > delay) is clipped to zero (``delay_clipped``).
   I.i.d. jitter would reorder most messages at 1 kHz, and a plain FIFO clamp of i.i.d. samples
   would raise the mean delay far above its setting.
4. **Duplication.** With probability ``dup`` a second copy is delivered at the same instant, right
   after the original (it takes no link time).
5. **Reordering.** With probability ``reorder`` a message is held back and delivered right after
   the next accepted message (and that one's duplicate), at that message's delivery time: it
   arrives out of order by one. A message that releases a held one is never held itself, so each
   reordering is a swap with the successor; the hold probability is reorder/(1 − reorder) so that
   the fraction of accepted messages reordered is ``reorder``. If no successor is scheduled within
   ``REORDER_HOLD_S`` of the held message's own delivery time (the stream paused or ended), the
   held message is delivered at its delivery time + ``REORDER_HOLD_S``, in order
   (``reorder_timeouts``): it is never lost.

Random numbers come from four independent streams (loss, jitter, duplication, reordering) spawned
from the seed, each drawn in blocks of ``K`` and consumed one value per offered message, so the
same seed gives the same events, and switching one impairment on does not change another's draws.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque

import numpy as np

from netem.spec import NetemConfig

# Random numbers drawn per block; jitter: samples per monotone half-period (256 ms at 1 kHz, a
# tenth of a skill's period). Long blocks sweep the delay slowly, which time-warps a stream
# seen through it: at K = 4096 the delay changed by 1.5% of real time for 4 s, and a skill
# learned through it came out 1.2% slow. Shorter blocks clamp more (K = 64: a quarter of the
# messages, +9% on the jitter); at 256, 4% are clamped and the jitter reads +3%.
K = 256
REORDER_HOLD_S = 0.1  # longest a held-back message waits for a successor
TIME_EPS_S = 1e-9  # release tolerance, s


class Impairment:
    """One direction's impairment: :meth:`offer` messages, :meth:`release` those due."""

    def __init__(self, cfg: NetemConfig, seed: int):
        self.cfg = cfg
        streams = np.random.SeedSequence(seed).spawn(4)
        self._rng_loss, self._rng_jit, self._rng_dup, self._rng_re = (
            np.random.default_rng(s) for s in streams
        )
        self._null = cfg.is_null
        self._delay = cfg.delay_ms * 1e-3
        self._jitter = cfg.jitter_ms * 1e-3
        self._loss = cfg.loss
        self._gilbert = cfg.burst is not None
        self._r = 1.0 / cfg.burst if cfg.burst is not None else 1.0
        self._p = cfg.loss * self._r / (1.0 - cfg.loss)
        self._bad = False
        self._dup = cfg.dup
        self._hold = cfg.reorder / (1.0 - cfg.reorder) if cfg.reorder else 0.0
        self._s_per_byte = 8.0 / cfg.rate_bps if cfg.rate_bps is not None else 0.0
        self._limit = cfg.limit
        self._link: deque[float] = deque()  # departure times of the messages on the link
        self._link_free = -math.inf
        self._last = -math.inf  # latest scheduled delivery time
        self._last_now = -math.inf
        self._heap: list[tuple[float, int, bytes, float | None]] = []
        self._counter = itertools.count()
        self._held: tuple[float, bytes, float, bool] | None = None  # deadline, payload, t0, dup
        self._i = K  # index in the current blocks; K: draw new blocks at the next offer
        self._block = 0
        self._u_loss: list[float] = []
        self._u_jit: list[float] = []
        self._u_dup: list[float] = []
        self._u_re: list[float] = []
        self._prev_lost = False
        self._offered = 0
        self._delivered = 0
        self._lost_random = 0
        self._queue_drops = 0
        self._duplicated = 0
        self._reordered = 0
        self._reorder_timeouts = 0
        self._jitter_clamped = 0
        self._delay_clipped = 0
        self._bursts = 0
        self._n_delay = 0
        self._sum_d = 0.0  # sums of (delay − configured delay), for exact mean and std
        self._sum_d2 = 0.0

    # Draw the next block of K values of every enabled stream (jitter: sorted, alternating).
    def _refill(self) -> None:
        if self._loss:
            self._u_loss = self._rng_loss.random(K).tolist()
        if self._jitter:
            if self.cfg.dist == "normal":
                s = self._rng_jit.normal(0.0, self._jitter, K)
            else:
                s = self._rng_jit.uniform(-self._jitter, self._jitter, K)
            s.sort()
            self._u_jit = (s[::-1] if self._block % 2 else s).tolist()
        if self._dup:
            self._u_dup = self._rng_dup.random(K).tolist()
        if self._hold:
            self._u_re = self._rng_re.random(K).tolist()
        self._block += 1
        self._i = 0

    # Schedule one message (and its duplicate) for delivery at t.
    def _push(self, t: float, payload: bytes, t0: float | None, dup: bool) -> None:
        heapq.heappush(self._heap, (t, next(self._counter), payload, t0))
        if dup:
            heapq.heappush(self._heap, (t, next(self._counter), payload, None))

    def offer(self, payload: bytes, now: float) -> None:
        """One message reaches the layer at the receiver's time ``now`` (s, non-decreasing)."""
        if now < self._last_now:
            raise ValueError(f"offer: time went back from {self._last_now!r} to {now!r}")
        self._last_now = now
        self._offered += 1
        if self._null:
            heapq.heappush(self._heap, (now, next(self._counter), payload, now))
            return
        i = self._i
        if i == K:
            self._refill()
            i = 0
        self._i = i + 1
        if self._loss and self._lost(self._u_loss[i]):
            return
        t = now
        if self._s_per_byte:
            t = self._serialised(len(payload), now)
            if t is None:  # the queue is full
                return
        if self._jitter:
            d = self._delay + self._u_jit[i]
            if d < 0.0:
                d = 0.0
                self._delay_clipped += 1
            t += d
        else:
            t += self._delay
        if t < self._last:
            t = self._last
            self._jitter_clamped += 1
        self._last = t
        dup = self._dup != 0.0 and self._u_dup[i] < self._dup
        if dup:
            self._duplicated += 1
        held = self._held
        if held is not None:
            self._held = None
            deadline, h_payload, h_t0, h_dup = held
            if t <= deadline:
                self._push(t, payload, now, dup)
                self._push(t, h_payload, h_t0, h_dup)
                self._reordered += 1
                return
            self._push(deadline, h_payload, h_t0, h_dup)
            self._reorder_timeouts += 1
        if self._hold and self._u_re[i] < self._hold:
            self._held = (t + REORDER_HOLD_S, payload, now, dup)
            return
        self._push(t, payload, now, dup)

    def _lost(self, u: float) -> bool:
        """Whether the message drawn ``u`` is lost (Bernoulli, or the Gilbert–Elliott chain's
        step); counts losses and bursts."""
        if self._gilbert:
            lost = self._bad = (u >= self._r) if self._bad else (u < self._p)
        else:
            lost = u < self._loss
        if lost:
            self._lost_random += 1
            if not self._prev_lost:
                self._bursts += 1
        self._prev_lost = lost
        return lost

    def _serialised(self, size: int, now: float) -> float | None:
        """When a message of ``size`` bytes offered at ``now`` has left the rate-limited link
        (its queue of ``limit`` messages), or None if that queue is full (counted)."""
        link = self._link
        while link and link[0] <= now:
            link.popleft()
        if len(link) >= self._limit:
            self._queue_drops += 1
            return None
        free = self._link_free
        t = (now if now > free else free) + size * self._s_per_byte
        self._link_free = t
        link.append(t)
        return t

    def release(self, now: float) -> list[bytes]:
        """Every message due by ``now``, in delivery order (removed from the layer). Due times
        within ``TIME_EPS_S`` of ``now`` count as due: a 30 ms delay offered at k·1 ms is
        released at tick k + 30 whatever the rounding of k·0.001 + 0.03."""
        now += TIME_EPS_S
        held = self._held
        if held is not None and held[0] <= now:
            self._held = None
            self._push(held[0], held[1], held[2], held[3])
            self._reorder_timeouts += 1
        heap = self._heap
        if not heap or heap[0][0] > now:
            return []
        out = []
        ref = self._delay
        s1 = s2 = 0.0
        n = 0
        pop = heapq.heappop
        while heap and heap[0][0] <= now:
            t, _, payload, t0 = pop(heap)
            out.append(payload)
            if t0 is not None:
                d = t - t0 - ref
                s1 += d
                s2 += d * d
                n += 1
        self._sum_d += s1
        self._sum_d2 += s2
        self._n_delay += n
        self._delivered += len(out)
        return out

    def pending(self) -> int:
        """Messages (and copies) offered and not yet released."""
        held = self._held
        return len(self._heap) + (0 if held is None else 1 + held[3])

    def stats(self) -> dict:
        """Counters and measured rates; delays are delivery − offer time of delivered originals
        (population std), rates are over offered messages."""
        offered = self._offered
        lost = self._lost_random + self._queue_drops
        n = self._n_delay
        if n:
            m = self._sum_d / n
            mean_ms: float | None = 1e3 * (self._delay + m)
            std_ms: float | None = 1e3 * math.sqrt(max(0.0, self._sum_d2 / n - m * m))
        else:
            mean_ms = std_ms = None

        def rate(count: int) -> float:
            return count / offered if offered else 0.0

        return {
            "offered": offered,
            "delivered": self._delivered,
            "pending": self.pending(),
            "lost_random": self._lost_random,
            "queue_drops": self._queue_drops,
            "lost": lost,
            "duplicated": self._duplicated,
            "reordered": self._reordered,
            "reorder_timeouts": self._reorder_timeouts,
            "jitter_clamped": self._jitter_clamped,
            "delay_clipped": self._delay_clipped,
            "mean_delay_ms": mean_ms,
            "std_delay_ms": std_ms,
            "loss_rate": rate(self._lost_random),
            "bursts": self._bursts,
            "mean_burst": self._lost_random / self._bursts if self._bursts else 0.0,
            "dup_rate": rate(self._duplicated),
            "reorder_rate": rate(self._reordered),
        }
