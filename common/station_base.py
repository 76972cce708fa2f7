"""What both stations share: the clock, the peer link, the message receiver, the trace.

A station is stepped by a runner (the real-time :class:`common.loop.RateLoop` or the lockstep
runner): :meth:`tick` once per period, :meth:`coast` through skipped periods.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from common.errors import MessageError
from common.linkauth import AUTH_REJECTIONS, LinkAuth
from common.liveliness import LinkConfig, PeerMonitor
from common.messages import Message, MessageLimits, encode
from common.receiver import Receiver
from common.transport import Transport, peer_of

if TYPE_CHECKING:
    from netem.model import Impairment

_log = logging.getLogger("teleteach.link")
DELAY_EWMA = 0.002  # weight of each accepted message in PeerLink.delay_s (0.5 s at 1 kHz)
# The peer's differenced acceleration goes through two first-order low-passes, each of time
# constant T = max(ACCEL_FILTER_S, τ/2) for a one-way delay τ. That band-limits the prediction's
# second-order term, whose gain (ωτ)²/2 grows with frequency: through the filter it never exceeds
# (τ/T)²/2 = 2 of the motion (a contact's 10 Hz chatter, which went round the bilateral loop
# and grew: S2's student rang at 0.5 m/s through a 10 ms filter at 50 ms, and the scenario
# diverged through a 50 ms one at 100 ms), while a skill's motion (ωT ≤ 0.16 at 1 Hz and
# 50 ms) keeps 95% or more of its acceleration.
ACCEL_FILTER_S = 0.025
ACCEL_MAX = 13.0  # m/s², the Panda's Cartesian translational acceleration limit (libfranka)


class PeerLink:
    """Receives and validates the peer's messages, tracks its presence, publishes ours.

    ``clock`` gives the time base of stamps, delays and the liveliness timeout (simulated time in
    lockstep, wall time in real time). ``impairment`` (netem) sits between the transport and the
    validator on the incoming direction, so its delays are in this station's time base.

    Every message travels in an authenticated frame (:mod:`common.linkauth`) keyed by the
    transport's session name and ``session_key``: a frame is opened (tag, then replay state)
    before the impairment and the validator see its payload, so a forged or replayed frame is
    only counted (``auth_failed``, ``replayed``). A new epoch is a restarted peer, whose seq
    starts again: only then is the validator's sequence reset.
    """

    def __init__(
        self,
        role: str,
        transport: Transport,
        link: LinkConfig,
        limits: MessageLimits,
        clock: Callable[[], float],
        impairment: Impairment | None = None,
        predicts: bool = False,
        protocol: str = "",
    ) -> None:
        self.role = role
        self.impairment = impairment  # netem on the incoming direction, on this station's clock
        self.transport = transport
        self.cfg = link
        self.clock = clock
        # the peer's message kind: "student"/"teacher", "rolling_…" for the rolling stations
        self.receiver = Receiver(protocol + peer_of(role), limits, link.act_on_age_s)
        self.auth = LinkAuth(role, peer_of(role), transport.session_name, transport.session_key)
        self.auth_counts = dict.fromkeys(AUTH_REJECTIONS, 0)
        self.monitor = PeerMonitor(1e-3 * link.peer_timeout_ms)
        self.last: Message | None = None
        self.previous: Message | None = None
        self.sent = 0  # published while the peer was present
        self.unheard = 0  # published while it was not
        self.seq = 0
        self.coupled_since = float("inf")  # clock time the current presence began
        self.delay_s: float | None = None  # recent one-way delay (stamp to acceptance), EWMA
        self.gaps = 0  # messages missing from the peer's sequence between accepted ones
        self._foh_max_s = 1e-3 * link.foh_max_ms
        # the peer's acceleration for predicted(), tracked only if this link ``predicts``: its
        # velocities differenced over their stamps, low-passed twice (first stage _accel_stage)
        self.predicts = predicts
        self.accel = [0.0, 0.0, 0.0]  # m/s², plain floats (three numbers, read every tick)
        self._accel_stage = [0.0, 0.0, 0.0]

    def poll(self) -> str | None:
        """Take every pending message; returns "present" / "lost" when presence changes."""
        now = self.clock()
        payloads = [p for p in map(self._open, self.transport.drain()) if p is not None]
        if self.impairment is not None:
            for payload in payloads:
                self.impairment.offer(payload, now)
            payloads = self.impairment.release(now)
        for payload in payloads:
            msg = self.receiver.accept(payload, now)
            if msg is not None:
                if self.last is not None and msg.seq > self.last.seq + 1:
                    self.gaps += msg.seq - self.last.seq - 1
                if self.predicts:
                    self._track_accel(msg)
                self.previous, self.last = self.last, msg
                self.monitor.on_valid(now)
                d = now - msg.t
                self.delay_s = (
                    d if self.delay_s is None else self.delay_s + DELAY_EWMA * (d - self.delay_s)
                )
        event = self.monitor.update(now, self.transport.peer_token_alive())
        if event == "present":
            self.coupled_since = now
        elif event == "lost":  # the sequence stays: a restarted peer shows by its new epoch
            self.accel = [0.0, 0.0, 0.0]
            self._accel_stage = [0.0, 0.0, 0.0]
            self.coupled_since = float("inf")
        if event is not None:  # rare: once per change of presence
            _log.info("%s %s at t=%.3f", peer_of(self.role), event, now)
        return event

    def _open(self, frame: bytes) -> bytes | None:
        """The payload of a verified, fresh frame; None (counted) for any other."""
        opener = self.auth.opener
        epoch = opener.epoch
        try:
            payload = opener.open(frame)
        except MessageError as err:
            self.auth_counts[err.kind] += 1
            if self.auth_counts[err.kind] == 1:
                _log.warning("dropped a frame from the %s (%s)", peer_of(self.role), err)
            return None
        if epoch is not None and opener.epoch != epoch:
            self.receiver.reset_sequence()  # a restarted peer counts its seq from 0 again
            _log.info("%s restarted (a new epoch)", peer_of(self.role))
        return payload

    @property
    def present(self) -> bool:
        return self.monitor.present

    def coupling(self) -> float:
        """Weight in [0, 1] of the coupling to the peer: ramps in after (re)appearance."""
        if not self.monitor.present:
            return 0.0
        ramp = self.cfg.resume_ramp_s
        if ramp <= 0.0:
            return 1.0
        s = min(max((self.clock() - self.coupled_since) / ramp, 0.0), 1.0)
        return s * s * (3.0 - 2.0 * s)

    def held_position(self, msg: Message, max_s: float | None = None) -> np.ndarray:
        """The peer's position carried forward from its stamp to now with its velocity
        (first-order hold), for at most ``max_s`` (default ``foh_max_ms``)."""
        cap = self._foh_max_s if max_s is None else max_s
        age = min(max(self.clock() - msg.t, 0.0), cap)
        return msg.x + age * msg.xd

    def _track_accel(self, msg: Message) -> None:
        last = self.last
        if last is None:
            return
        h = msg.t - last.t
        if h <= 0.0:
            return
        tau = self.delay_s if self.delay_s is not None else 0.0
        w = h / (max(ACCEL_FILTER_S, 0.5 * tau) + h)
        v1, v0 = msg.xd.tolist(), last.xd.tolist()
        stage, acc = self._accel_stage, self.accel
        for i in range(3):  # three numbers: plain floats
            stage[i] += w * ((v1[i] - v0[i]) / h - stage[i])
            acc[i] += w * (stage[i] - acc[i])
        norm = math.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2)
        if norm > ACCEL_MAX:  # an impact or a restarted peer, not a motion to predict
            self.accel = [a * (ACCEL_MAX / norm) for a in acc]

    def predicted(self, msg: Message, max_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The peer's position and velocity carried forward from its stamp to now, for at most
        ``max_s``: in the table's plane at constant acceleration (x + τ ẋ + τ² ẍ / 2, ẋ + τ ẍ),
        along its normal to first order (there the motion is the contact's compliance, and
        its differenced acceleration is noise). To first order only, a periodic motion at ω
        comes out (ωτ)²/2 too large, and the delayed velocity in a PD acts as an extra
        stiffness D τ ω²: 2-3% of a line's amplitude at 50 ms, which the student learns."""
        x_p, xd_p = self._predict(msg, max_s)
        return np.array(x_p), np.array(xd_p)

    def _predict(self, msg: Message, max_s: float) -> tuple[list[float], list[float]]:
        if not self.predicts:
            raise RuntimeError("PeerLink.predicted needs a link made with predicts=True")
        tau = min(max(self.clock() - msg.t, 0.0), max_s)
        x, xd = msg.x.tolist(), msg.xd.tolist()
        a = self.accel if msg is self.last else (0.0, 0.0, 0.0)
        half = 0.5 * tau * tau
        x_p = [
            x[0] + tau * xd[0] + half * a[0],
            x[1] + tau * xd[1] + half * a[1],
            x[2] + tau * xd[2],
        ]
        return x_p, [xd[0] + tau * a[0], xd[1] + tau * a[1], xd[2]]

    def _foh(self, msg: Message) -> float:
        """How far to carry ``msg``'s fields forward along the change from the message before
        it, as a fraction of that change: age/gap, the age at most ``foh_max_ms`` and at most
        the gap between the two (0 when there is no previous message to take a rate from)."""
        prev = self.previous
        if prev is None or msg is not self.last or msg.t <= prev.t:
            return 0.0
        # never further ahead than the gap between those two: a step (the operator letting go)
        # carried forward over a 5 ms hold would overshoot five times
        gap = msg.t - prev.t
        return min(max(self.clock() - msg.t, 0.0), self._foh_max_s, gap) / gap

    def held(self, msg: Message, field: str) -> np.ndarray:
        """Any vector field of the peer's last message carried forward to now at the rate seen
        between its last two messages (first-order hold, :meth:`_foh`)."""
        value = getattr(msg, field)
        k = self._foh(msg)
        if k == 0.0:
            return value
        return value + k * (value - getattr(self.previous, field))

    def teleop_target(
        self, msg: Message, max_s: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The teacher's position, velocity and the operator's force for P1 (8), now: x-y and
        their rates :meth:`predicted` over the delay (at most ``max_s``), the normal over the
        first-order hold only (the contact's own loop stays as it is: position by
        :meth:`held_position`, velocity and force by :meth:`held`)."""
        x_d, xd_d = self._predict(msg, max_s)
        age = min(max(self.clock() - msg.t, 0.0), self._foh_max_s)
        x_d[2] = float(msg.x[2]) + age * float(msg.xd[2])
        k = self._foh(msg)
        f_d = msg.f_h
        if k != 0.0:
            prev = self.previous
            xd_d[2] += k * (xd_d[2] - float(prev.xd[2]))
            f_d = f_d + k * (f_d - prev.f_h)
        return np.array(x_d), np.array(xd_d), f_d

    def publish(self, make: Callable[[int, float], Message]) -> None:
        self.transport.publish(self.auth.sealer.seal(encode(make(self.seq, self.clock()))))
        self.seq += 1
        if self.monitor.present:
            self.sent += 1
        else:  # published while no peer was there to hear it: not sent to anyone, not lost
            self.unheard += 1

    def stats(self) -> dict:
        s = self.receiver.stats()
        s["sent"] = self.sent
        s["unheard"] = self.unheard
        s.update(self.auth_counts)  # auth_failed, replayed: frames dropped before decoding
        s["events"] = [{"t": t, "event": e} for t, e in self.monitor.events]
        if self.impairment is not None:
            s["impairment"] = self.impairment.stats()
        return s


def rms(sum_sq: float, n: int) -> float | None:
    return float(np.sqrt(sum_sq / n)) if n else None


class StationClock:
    """Time of a station: ``k`` periods of ``dt`` since it started, and the clock its messages
    and liveliness use (set ``k``, ``dt`` and ``clock_origin`` in the station's constructor)."""

    k: int
    dt: float
    clock_origin: float

    def sim_time(self) -> float:
        return self.k * self.dt

    def clock(self) -> float:
        """The time base of stamps, delays and the liveliness timeout: the instant this tick's
        state belongs to. Simulated time in lockstep; in real time the runner sets
        ``clock_origin`` so that it is the wall-clock time of the tick's deadline (shared by
        the stations of one machine, NTP across machines)."""
        return self.clock_origin + self.k * self.dt


class Divergence:
    """Running check of results.json ``diverged``: |x − centre| > 0.5 m, |f| > 200 N, non-finite."""

    MAX_DEVIATION_M = 0.5
    MAX_FORCE_N = 200.0

    def __init__(self, centre: np.ndarray) -> None:
        self.centre = np.array(centre, dtype=float)
        self._centre = self.centre.tolist()
        self.max_deviation_m = 0.0
        self.max_force_n = 0.0
        self.finite = True

    def check(self, x: np.ndarray, f: np.ndarray) -> None:
        (x0, x1, x2), (c0, c1, c2), (f0, f1, f2) = x.tolist(), self._centre, f.tolist()
        dev = math.sqrt((x0 - c0) ** 2 + (x1 - c1) ** 2 + (x2 - c2) ** 2)
        force = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if not (math.isfinite(dev) and math.isfinite(force)):
            self.finite = False
            return
        self.max_deviation_m = max(self.max_deviation_m, dev)
        self.max_force_n = max(self.max_force_n, force)

    @property
    def diverged(self) -> bool:
        return (
            not self.finite
            or self.max_deviation_m > self.MAX_DEVIATION_M
            or self.max_force_n > self.MAX_FORCE_N  # |f| as the Euclidean norm
        )

    def summary(self) -> dict:
        return {
            "diverged": self.diverged,
            "max_deviation_m": self.max_deviation_m,
            "max_force_n": self.max_force_n,
        }
