"""PeerLink's prediction of the peer's motion over the link's delay (the PD+ pull of P1 (1)-(2)
and the student's tracking (8) aim at it): second order in the table's plane, band-limited,
bounded, first order along the normal."""

from __future__ import annotations

import numpy as np

from common.linkauth import LinkAuth
from common.liveliness import LinkConfig
from common.messages import MessageLimits, TeacherState, encode
from common.station_base import ACCEL_MAX, PeerLink
from common.transport import InprocBus
from netem.model import Impairment
from netem.spec import parse_spec

DT = 1e-3


class _Peer:
    """A teacher end publishing a prescribed motion at 1 kHz to a student-side PeerLink with a
    50 ms (netem) delay, both on one simulated clock."""

    def __init__(self, spec: str = "delay=50ms"):
        self.t = 0.0
        self.bus = InprocBus()
        self.sender = self.bus.end("teacher")
        self.seal = LinkAuth("teacher", "student", self.bus.session, None).sealer.seal
        impairment = Impairment(parse_spec(spec), 0)
        self.link = PeerLink(
            "student",
            self.bus.end("student"),
            LinkConfig(),
            MessageLimits(),
            lambda: self.t,
            impairment,
            predicts=True,
        )
        self.seq = 0

    def step(self, x: np.ndarray, xd: np.ndarray) -> None:
        msg = TeacherState(self.seq, self.t, x, xd, np.zeros(3))
        self.sender.publish(self.seal(encode(msg)))
        self.seq += 1
        self.bus.flush()
        self.t += DT
        self.link.poll()


def _circle(t: float, a: float, w: float) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([a * np.cos(w * t), a * np.sin(w * t), 0.2 + 0.01 * np.sin(w * t)])
    xd = np.array([-a * w * np.sin(w * t), a * w * np.cos(w * t), 0.01 * w * np.cos(w * t)])
    return x, xd


def test_a_periodic_motion_is_predicted_to_second_order_over_the_delay():
    a, w = 0.08, 3.1  # the paper's fastest skill: ωτ = 0.155 at 50 ms
    peer = _Peer()
    first, second, vel_first, vel_second = [], [], [], []
    for _ in range(3000):
        peer.step(*_circle(peer.t, a, w))
        if peer.t > 1.0:
            msg = peer.link.last
            now_x, now_xd = _circle(peer.t, a, w)  # where the peer is now
            x2, xd2 = peer.link.predicted(msg, 0.1)
            x1 = peer.link.held_position(msg, 0.1)
            first.append(np.linalg.norm(x1[:2] - now_x[:2]))
            second.append(np.linalg.norm(x2[:2] - now_x[:2]))
            vel_first.append(np.linalg.norm(msg.xd[:2] - now_xd[:2]))
            vel_second.append(np.linalg.norm(xd2[:2] - now_xd[:2]))
            # along the normal: first order, as held_position
            assert abs(x2[2] - x1[2]) < 1e-12 and xd2[2] == msg.xd[2]
    tau = 0.05
    # first order errs by (ωτ)²/2 of the radius; the constant-acceleration model by an order less
    assert np.mean(first) > 0.8 * a * (w * tau) ** 2 / 2
    assert np.mean(second) < 0.25 * np.mean(first)
    # the delayed velocity errs by ωτ of the speed; predicted, by a fraction of it
    assert np.mean(vel_second) < 0.3 * np.mean(vel_first)


def test_the_acceleration_estimate_ignores_fast_chatter_and_is_bounded():
    peer = _Peer()
    w_fast = 2 * np.pi * 20.0  # 20 Hz: contact chatter, not a skill
    amp_v = 0.05
    seen = []
    for _ in range(2000):
        t = peer.t
        xd = np.array([amp_v * np.sin(w_fast * t), 0.0, 0.0])
        x = np.array([-amp_v / w_fast * np.cos(w_fast * t), 0.0, 0.2])
        peer.step(x, xd)
        if t > 0.5:
            seen.append(abs(peer.link.accel[0]))
    true_accel = amp_v * w_fast
    assert max(seen) < 0.25 * true_accel  # the predictor would otherwise amplify it ~(ωτ)²/2
    # an impact: the velocity jumps by 2 m/s between two messages
    peer.step(np.array([0.0, 0.0, 0.2]), np.array([2.0, 0.0, 0.0]))
    assert np.linalg.norm(peer.link.accel) <= ACCEL_MAX + 1e-9


def test_a_message_older_than_the_last_is_carried_forward_to_first_order_only():
    peer = _Peer()
    for _ in range(300):
        peer.step(*_circle(peer.t, 0.08, 3.1))
    old = peer.link.previous
    x, xd = peer.link.predicted(old, 0.1)
    np.testing.assert_allclose(x, peer.link.held_position(old, 0.1))
    np.testing.assert_allclose(xd, old.xd)


def test_the_second_order_term_stays_within_twice_the_motion_at_every_frequency():
    # at 100 ms one way the term's gain (ωτ)²/2 is 2 at 0.3 Hz and 79 at 20 Hz; the filter
    # bounds it (a one-pole 50 ms filter let 2.6 through at 5 Hz, and the scenario diverged)
    amp = 0.01
    for hz in (1.0, 2.0, 5.0, 10.0, 20.0):
        w = 2 * np.pi * hz
        peer = _Peer("delay=100ms")
        worst = 0.0
        for _ in range(2500):
            t = peer.t
            peer.step(
                np.array([amp * np.sin(w * t), 0.0, 0.2]),
                np.array([amp * w * np.cos(w * t), 0.0, 0.0]),
            )
            if t > 1.0:
                msg = peer.link.last
                extra = peer.link.predicted(msg, 0.1)[0] - peer.link.held_position(msg, 0.1)
                worst = max(worst, abs(extra[0]) / amp)
        assert worst <= 2.0, (hz, worst)
