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
- a ``router`` (stations and recorder its clients) relays: to each station it grants what that
  station's peer may do, and the recorder's reading; the stations and the recorder grant the
  router what they grant the peers it relays. The router holds no ``session.key``: it cannot
  seal a frame, so what it relays is still authenticated end to end.
"""

from __future__ import annotations

from collections.abc import Callable

from common.transport import ROLES, alive_key, peer_of, state_key

RECORDER = "recorder"
ROUTER = "router"
WATCH = ("declare_liveliness_subscriber", "liveliness_query")  # reading a liveliness token
Grant = tuple[str, str, tuple[str, ...], tuple[str, ...]]


def station_grants(role: str, session: str) -> list[Grant]:
    """What a station of ``role`` allows its peer and the recorder."""
    peer = peer_of(role)
    own_s, own_a = state_key(session, role), alive_key(session, role)
    peer_s, peer_a = state_key(session, peer), alive_key(session, peer)
    grants: list[Grant] = []
    for cn in (peer, ROUTER):  # the peer directly, or the router that relays it
        grants += [
            (cn, "ingress", ("put",), (peer_s,)),
            (cn, "ingress", ("liveliness_token",), (peer_a,)),
            (cn, "ingress", ("declare_subscriber",), (own_s,)),
            (cn, "ingress", WATCH, (own_a,)),
            (cn, "egress", ("put",), (own_s,)),
            (cn, "egress", ("liveliness_token",), (own_a,)),
            (cn, "egress", ("declare_subscriber",), (peer_s,)),
            (cn, "egress", WATCH, (peer_a,)),
        ]
    return grants + [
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
        for cn in (station, ROUTER):  # the station directly, or the router that relays it
            grants += [
                (cn, "ingress", ("put",), (s,)),
                (cn, "ingress", ("liveliness_token",), (a,)),
                (cn, "egress", ("declare_subscriber",), (s,)),
                (cn, "egress", WATCH, (a,)),
            ]
    return grants


def router_grants(role: str, session: str) -> list[Grant]:
    """What the router allows its clients: each station what its peer would allow it (put its
    state, its token, subscribe to and watch the peer's), the recorder its reading."""
    grants: list[Grant] = []
    for station in ROLES:
        peer = peer_of(station)
        own_s, own_a = state_key(session, station), alive_key(session, station)
        peer_s, peer_a = state_key(session, peer), alive_key(session, peer)
        grants += [
            (station, "ingress", ("put",), (own_s,)),
            (station, "ingress", ("liveliness_token",), (own_a,)),
            (station, "ingress", ("declare_subscriber",), (peer_s,)),
            (station, "ingress", WATCH, (peer_a,)),
            (station, "egress", ("put",), (peer_s,)),
            (station, "egress", ("liveliness_token",), (peer_a,)),
            (station, "egress", ("declare_subscriber",), (own_s,)),
            (station, "egress", WATCH, (own_a,)),
        ]
    both_s = tuple(state_key(session, r) for r in ROLES)
    both_a = tuple(alive_key(session, r) for r in ROLES)
    return grants + [
        (RECORDER, "ingress", ("declare_subscriber",), both_s),
        (RECORDER, "ingress", WATCH, both_a),
        (RECORDER, "egress", ("put",), both_s),
        (RECORDER, "egress", ("liveliness_token",), both_a),
    ]


#: The grants of each role that can hold a certificate.
GRANTS: dict[str, Callable[[str, str], list[Grant]]] = {
    "teacher": station_grants,
    "student": station_grants,
    RECORDER: recorder_grants,
    ROUTER: router_grants,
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
