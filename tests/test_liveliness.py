"""Peer presence from valid messages and liveliness tokens."""

from __future__ import annotations

from common.liveliness import PeerMonitor


def test_presence_follows_valid_messages_with_the_timeout():
    m = PeerMonitor(timeout_s=0.1)
    assert m.update(0.0) is None and not m.present  # never seen
    m.on_valid(0.01)
    assert m.update(0.01) == "present"
    assert m.update(0.10) is None and m.present
    assert m.update(0.111) == "lost"  # no valid message for more than 100 ms
    m.on_valid(0.5)
    assert m.update(0.5) == "present"  # back, without any restart
    assert [e for _, e in m.events] == ["present", "lost", "present"]


def test_a_vanished_token_drops_the_peer_at_once_and_only_new_messages_bring_it_back():
    m = PeerMonitor(timeout_s=0.1)
    m.on_valid(0.0)
    assert m.update(0.0, token_alive=True) == "present"
    assert m.update(0.01, token_alive=False) == "lost"  # token gone before the timeout
    assert m.update(0.02, token_alive=False) is None  # no flapping on the last fresh message
    m.on_valid(0.5)
    assert m.update(0.5, token_alive=True) == "present"


def test_a_token_not_yet_seen_does_not_hide_a_talking_peer():
    m = PeerMonitor(timeout_s=0.1)
    m.on_valid(0.0)
    assert m.update(0.0, token_alive=False) == "present"
