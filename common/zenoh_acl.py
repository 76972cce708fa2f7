"""The access control of a ``--tls`` session: default-deny, by certificate common name, bound
to one session's keys (pure: builds the ``access_control`` table zenoh's config takes).

A rule allows a message when one of its keys *includes* the message's key, so a wildcard
subscription such as ``teleteach/**`` matches no rule and is denied: nobody can snoop.
Subscriptions and liveliness (tokens, their subscribers and queries) are allowed in both flows,
since a denied declaration is dropped silently and the peer's presence would never be seen.

Grants, each ``(common name, flow, messages, keys)``:

- a station (``teacher``/``student``) with its peer: it takes the peer's state and token, and
  the peer's subscription to its own state and watch of its own token; it sends its state and
  token, its subscription to the peer's state and its watch of the peer's token.
- a station with ``recorder``: the recorder may subscribe to both state keys and watch both
  tokens; the station sends it its own state and token. Nothing the recorder puts or declares
  as a token is taken: it only reads.
- ``recorder`` itself takes each station's state and token and sends its subscriptions.

A further role adds its builder to :data:`GRANTS` (a router relays both stations' keys).
"""

from __future__ import annotations

from collections.abc import Callable

from common.transport import ROLES, alive_key, peer_of, state_key

RECORDER = "recorder"
WATCH = ("declare_liveliness_subscriber", "liveliness_query")  # reading a liveliness token
Grant = tuple[str, str, tuple[str, ...], tuple[str, ...]]


def station_grants(role: str, session: str) -> list[Grant]:
    """What a station of ``role`` allows its peer and the recorder."""
    peer = peer_of(role)
    own_s, own_a = state_key(session, role), alive_key(session, role)
    peer_s, peer_a = state_key(session, peer), alive_key(session, peer)
    return [
        (peer, "ingress", ("put",), (peer_s,)),
        (peer, "ingress", ("liveliness_token",), (peer_a,)),
        (peer, "ingress", ("declare_subscriber",), (own_s,)),
        (peer, "ingress", WATCH, (own_a,)),
        (peer, "egress", ("put",), (own_s,)),
        (peer, "egress", ("liveliness_token",), (own_a,)),
        (peer, "egress", ("declare_subscriber",), (peer_s,)),
        (peer, "egress", WATCH, (peer_a,)),
        (RECORDER, "ingress", ("declare_subscriber",), (own_s, peer_s)),
        (RECORDER, "ingress", WATCH, (own_a, peer_a)),
        (RECORDER, "egress", ("put",), (own_s,)),
        (RECORDER, "egress", ("liveliness_token",), (own_a,)),
    ]


def recorder_grants(role: str, session: str) -> list[Grant]:
    """What the recorder allows each station: their states and tokens in, its reading out."""
    grants: list[Grant] = []
    for station in ROLES:
        s, a = state_key(session, station), alive_key(session, station)
        grants += [
            (station, "ingress", ("put",), (s,)),
            (station, "ingress", ("liveliness_token",), (a,)),
            (station, "egress", ("declare_subscriber",), (s,)),
            (station, "egress", WATCH, (a,)),
        ]
    return grants


#: The grants of each role that can hold a certificate.
GRANTS: dict[str, Callable[[str, str], list[Grant]]] = {
    "teacher": station_grants,
    "student": station_grants,
    RECORDER: recorder_grants,
}


def access_control(role: str, session: str) -> dict:
    """Zenoh's ``access_control`` table for ``role`` in ``session``: default deny, then the
    grants of :data:`GRANTS`, each bound to its certificate common name."""
    if role not in GRANTS:
        raise ValueError(f"role must be one of {tuple(GRANTS)}, got {role!r}")
    rules, by_cn = [], {}
    for i, (cn, flow, messages, keys) in enumerate(GRANTS[role](role, session)):
        rule_id = f"r{i}-{cn}-{flow}"
        rules.append(
            {
                "id": rule_id,
                "messages": list(messages),
                "flows": [flow],
                "permission": "allow",
                "key_exprs": list(keys),
            }
        )
        by_cn.setdefault(cn, []).append(rule_id)
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": f"cn-{cn}", "cert_common_names": [cn]} for cn in by_cn],
        "policies": [
            {"id": f"p-{cn}", "rules": ids, "subjects": [f"cn-{cn}"]} for cn, ids in by_cn.items()
        ],
    }
