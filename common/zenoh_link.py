"""The Zenoh transport: the only module of the project that imports ``zenoh``.

One session per process. A station publishes its state with explicit QoS (drop on congestion,
high priority, express), reads the peer's state from a ring channel without blocking, and watches
the peer's liveliness token through a callback that only flips a flag.
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import zenoh

from common.errors import ConfigError, TransportError
from common.pki import read_session_key
from common.transport import alive_key, peer_of, state_key
from common.zenoh_acl import access_control

MODES = ("peer", "client", "router")
KEEP_ALIVES_PER_LEASE = 4  # keep-alive messages sent per lease (zenoh's own ratio)
LEASE_MS_RANGE = (100, 600_000)
PRIORITIES = {
    "real_time": zenoh.Priority.REAL_TIME,
    "interactive_high": zenoh.Priority.INTERACTIVE_HIGH,
    "interactive_low": zenoh.Priority.INTERACTIVE_LOW,
    "data_high": zenoh.Priority.DATA_HIGH,
    "data": zenoh.Priority.DATA,
}
_ENDPOINT = re.compile(r"^[a-z][a-z0-9+.-]*/\S+$")
_KEY_CHUNK = re.compile(r"^[^/*$?#\s]+$")
_RUST_LOCATION = re.compile(r" at /\S+?\.rs:\d+\.?")


@dataclass(frozen=True)
class ZenohConfig:
    """How this process joins the Zenoh network (the ``[zenoh]`` table of a station config).

    ``max_block_us`` bounds how long ``publish`` waits for a free transmit batch (a stalled
    sender thread) before zenoh drops the message (congestion control DROP; drops are silent).
    ``retry_ms`` is the constant period at which lost ``connect`` endpoints are retried (zenoh's
    default backs off from 1 s to 4 s, too slow to see a restarted peer come back).
    ``rx_queue`` is how many of the peer's newest messages are kept between two ``drain()``.
    ``tls`` is a folder made by ``teleteach certs`` (empty: plain links): mutual TLS with the
    certificate of the session's role, ``tls/`` endpoints only, and a default-deny access
    control by certificate common name (:mod:`common.zenoh_acl`).
    ``lease_ms`` is the link lease this session announces: a peer that hears nothing from it
    (not even a keep-alive, sent every lease/4) for that long closes the link and drops its
    liveliness tokens, so a silent partition or a stopped process is seen within about a lease.
    ``mode = "router"`` is for ``teleteach router``; the stations behind it run as clients.
    """

    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    priority: str = "real_time"
    express: bool = True
    rx_queue: int = 256
    max_block_us: int = 1000
    retry_ms: int = 100
    tls: str = ""
    lease_ms: int = 1000

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"zenoh.mode must be one of {MODES}, got {self.mode!r}")
        for name in ("listen", "connect"):
            _check_endpoints(name, getattr(self, name))
        _check_tls(self)
        for name in ("multicast_scouting", "express"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"zenoh.{name} must be true or false, got {getattr(self, name)!r}")
        if self.priority not in PRIORITIES:
            raise ValueError(
                f"zenoh.priority must be one of {tuple(PRIORITIES)}, got {self.priority!r}"
            )
        for name in ("rx_queue", "max_block_us", "retry_ms"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"zenoh.{name} must be a positive integer, got {value!r}")
        lo, hi = LEASE_MS_RANGE
        lease = self.lease_ms
        if isinstance(lease, bool) or not isinstance(lease, int) or not lo <= lease <= hi:
            raise ValueError(f"zenoh.lease_ms must be an integer in [{lo}, {hi}] ms, got {lease!r}")
        if self.mode == "client" and self.listen:
            raise ValueError("zenoh.listen must be empty in client mode (a client cannot listen)")
        if not (self.listen or self.connect or self.multicast_scouting):
            raise ValueError(
                "zenoh: with multicast_scouting off, give a listen or a connect endpoint, "
                "otherwise this session can meet no one"
            )
        if self.mode == "client" and not self.connect and not self.multicast_scouting:
            raise ValueError("zenoh.connect: a client needs an endpoint to connect to")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ZenohConfig:
        """Build from a TOML table; lists become tuples, unknown keys are an error."""
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(known))
        if unknown:
            raise ValueError(f"unknown zenoh config key(s) {unknown}; valid keys: {known}")
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**kw)


def _check_endpoints(name: str, endpoints: object) -> None:
    if not isinstance(endpoints, tuple):
        raise ValueError(
            f"zenoh.{name} must be a tuple of endpoints such as ('tcp/127.0.0.1:7447',), "
            f"got {endpoints!r}"
        )
    for ep in endpoints:
        if not isinstance(ep, str) or not _ENDPOINT.match(ep):
            raise ValueError(
                f"zenoh.{name}: {ep!r} is not an endpoint of the form <proto>/<address>, "
                "e.g. 'tcp/127.0.0.1:7447'"
            )


def _check_tls(cfg: ZenohConfig) -> None:
    if not isinstance(cfg.tls, str):
        raise ValueError(f"zenoh.tls must be a folder path (a string), got {cfg.tls!r}")
    if not cfg.tls:
        return
    for name in ("listen", "connect"):
        for ep in getattr(cfg, name):
            if not ep.startswith("tls/"):
                raise ValueError(
                    f"zenoh.{name}: {ep!r} is not a tls/ endpoint; with zenoh.tls (--tls) set, "
                    f"every endpoint is tls/<host>:<port>, e.g. {'tls/' + ep.split('/', 1)[1]!r}"
                )
    if cfg.multicast_scouting:
        raise ValueError("zenoh.multicast_scouting must be false with zenoh.tls set")


def _tls_files(tls: str, role: str) -> dict[str, str]:
    """The readable CA, certificate and key of ``role`` in ``tls`` (absolute paths), or a
    :class:`ConfigError` naming the file."""
    folder = Path(tls)
    files = {"ca": folder / "ca.pem", "cert": folder / f"{role}.pem", "key": folder / f"{role}.key"}
    for path in files.values():
        try:
            with path.open("rb") as f:
                f.read(1)
        except OSError as e:
            raise ConfigError(
                f"zenoh.tls = {tls!r}: cannot read {path} ({e.strerror}); "
                "make the folder with teleteach certs --out"
            ) from None
    return {k: str(p.resolve()) for k, p in files.items()}


def _insert_tls(zcfg: zenoh.Config, tls: str, role: str | None, session: str | None) -> None:
    """Mutual TLS with ``role``'s certificate and the access control of ``role`` in
    ``session`` (only the CA's certificates connect; the SAN of a listener is checked)."""
    if not role or not session:
        raise ConfigError(f"zenoh.tls = {tls!r}: a TLS session needs its role and session name")
    if not _KEY_CHUNK.match(session):  # the access control's keys are built from it
        raise ConfigError(f"zenoh.tls: session name {session!r} must be one key chunk")
    try:
        acl = access_control(role, session)
    except ValueError as e:
        raise ConfigError(f"zenoh.tls = {tls!r}: {e}") from None
    f = _tls_files(tls, role)
    link = {
        "root_ca_certificate": f["ca"],
        "listen_certificate": f["cert"],
        "listen_private_key": f["key"],
        "connect_certificate": f["cert"],
        "connect_private_key": f["key"],
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }
    for key, value in link.items():
        zcfg.insert_json5(f"transport/link/tls/{key}", json.dumps(value))
    zcfg.insert_json5("access_control", json.dumps(acl))


def _reason(err: Exception) -> str:
    """A zenoh error message without the Rust source locations."""
    return _RUST_LOCATION.sub("", str(err)).strip()


def to_zenoh_config(
    cfg: ZenohConfig, role: str | None = None, session: str | None = None
) -> zenoh.Config:
    """The ``zenoh.Config`` for ``cfg`` (zenoh defaults for everything not named here); with
    ``cfg.tls``, the TLS and access control of ``role`` in ``session`` (both then needed)."""
    zcfg = zenoh.Config()
    retry = {"period_init_ms": cfg.retry_ms, "period_max_ms": cfg.retry_ms}
    zcfg.insert_json5("mode", json.dumps(cfg.mode))
    zcfg.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    zcfg.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    zcfg.insert_json5("connect/retry", json.dumps({**retry, "period_increase_factor": 1.0}))
    zcfg.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    zcfg.insert_json5(
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop", str(cfg.max_block_us)
    )
    zcfg.insert_json5("transport/link/tx/lease", str(cfg.lease_ms))
    zcfg.insert_json5("transport/link/tx/keep_alive", str(KEEP_ALIVES_PER_LEASE))
    if cfg.tls:
        _insert_tls(zcfg, cfg.tls, role, session)
    return zcfg


def open_session(
    cfg: ZenohConfig, role: str | None = None, session: str | None = None
) -> zenoh.Session:
    """Open a zenoh session (``role`` and ``session`` name the certificate and the access
    control with ``cfg.tls``); :class:`TransportError` names the endpoints and the cause,
    :class:`ConfigError` an unreadable TLS file."""
    where = f"mode={cfg.mode}, listen={list(cfg.listen)}, connect={list(cfg.connect)}"
    zcfg = to_zenoh_config(cfg, role, session)
    try:
        return zenoh.open(zcfg)
    except zenoh.ZError as e:
        reason = _reason(e)
        if "Address already in use" in reason:
            reason += " (another station or zenohd already listens there?)"
        raise TransportError(f"cannot open a zenoh session ({where}): {reason}") from e


def declare_publisher(session: zenoh.Session, key: str, cfg: ZenohConfig) -> zenoh.Publisher:
    """A publisher on ``key`` that drops rather than blocks on congestion, with ``cfg``'s QoS."""
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.DROP,
        priority=PRIORITIES[cfg.priority],
        express=cfg.express,
    )


def subscribe_bytes(
    session: zenoh.Session, key: str, on_payload: Callable[[bytes], None]
) -> zenoh.Subscriber:
    """A callback subscriber handing each payload as ``bytes``; keep the returned object alive.

    The callback runs on a zenoh thread: it must not block.
    """
    return session.declare_subscriber(key, lambda sample: on_payload(sample.payload.to_bytes()))


class FifoReceiver:
    """The payloads of ``key`` in arrival order, read blocking or not: for tools and benchmarks
    (a control loop reads :meth:`ZenohTransport.drain`). A full channel stalls zenoh's reader.

    A blocked :meth:`recv` is released, with :class:`TransportError`, by closing the session.
    """

    def __init__(self, session: zenoh.Session, key: str, capacity: int = 1024) -> None:
        self.key = key
        self._sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))

    def recv(self) -> bytes:
        try:
            return self._sub.recv().payload.to_bytes()
        except zenoh.ZError as e:
            raise TransportError(f"receiving on {self.key!r}: {_reason(e)}") from e

    def try_recv(self) -> bytes | None:
        sample = self._sub.try_recv()
        return None if sample is None else sample.payload.to_bytes()

    def undeclare(self) -> None:
        self._sub.undeclare()


def declare_token(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """A liveliness token on ``key``, present while this session lives (keep it)."""
    return session.liveliness().declare_token(key)


class PeerWatch:
    """Whether a liveliness token is present, kept as a flag by zenoh's callback thread."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._present = threading.Event()
        self._sub = session.liveliness().declare_subscriber(key, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._present.set()
        else:
            self._present.clear()

    @property
    def alive(self) -> bool:
        return self._present.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Block until the token is present or ``timeout_s`` passes; whether it is present."""
        return self._present.wait(timeout_s)

    def undeclare(self) -> None:
        self._sub.undeclare()


class ZenohTransport:
    """One station's end of the link over Zenoh (implements :class:`common.transport.Transport`).

    Publishes on ``state_key(session_name, role)``, receives the peer's state key, holds a token
    on ``alive_key(session_name, role)`` and watches the peer's. ``publish`` never raises on a
    send failure: it counts it in ``send_errors``. ``session_key`` is the ``session.key`` of
    ``cfg.tls`` (None without TLS), which keys the message frames (:mod:`common.linkauth`).
    """

    def __init__(self, role: str, session_name: str, cfg: ZenohConfig) -> None:
        self.role = role
        self.peer = peer_of(role)
        if not _KEY_CHUNK.match(session_name):
            raise ValueError(
                f"session name must be one key chunk (no '/', '*', '$', '?', '#' or blanks), "
                f"got {session_name!r}"
            )
        self.session_name = session_name
        self.session_key = read_session_key(Path(cfg.tls)) if cfg.tls else None
        self.send_errors = 0
        self._closed = False
        self._session = open_session(cfg, role, session_name)
        try:
            self._pub = declare_publisher(self._session, state_key(session_name, role), cfg)
            self._sub = self._session.declare_subscriber(
                state_key(session_name, self.peer), zenoh.handlers.RingChannel(cfg.rx_queue)
            )
            self._heard = threading.Event()  # set while a subscriber matches our publisher
            self._matching = self._pub.declare_matching_listener(self._on_matching)
            if self._pub.matching_status.matching:
                self._heard.set()
            self._token = declare_token(self._session, alive_key(session_name, role))
            self._watch = PeerWatch(self._session, alive_key(session_name, self.peer))
        except zenoh.ZError as e:
            self._session.close()
            raise TransportError(
                f"cannot declare the {role}'s zenoh entities of session {session_name!r}: "
                f"{_reason(e)}"
            ) from e

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        if status.matching:
            self._heard.set()
        else:
            self._heard.clear()

    def publish(self, payload: bytes) -> None:
        """Send this station's state; a failure is counted in ``send_errors``, never raised."""
        try:
            self._pub.put(payload)
        except zenoh.ZError:
            self.send_errors += 1

    def drain(self) -> list[bytes]:
        """The peer's payloads received since the last call, oldest first (non-blocking)."""
        out: list[bytes] = []
        if self._closed:
            return out
        while (sample := self._sub.try_recv()) is not None:
            out.append(sample.payload.to_bytes())
        return out

    def peer_token_alive(self) -> bool:
        return self._watch.alive

    def wait_for_peer(self, timeout_s: float) -> bool:
        """Block (never in a control loop) until the peer's token is seen and a subscriber of
        ours is matched (only then is a first publish not lost), or until the timeout."""
        deadline = time.monotonic() + timeout_s
        return self._watch.wait(timeout_s) and self._heard.wait(
            max(0.0, deadline - time.monotonic())
        )

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._watch.undeclare()
        self._matching.undeclare()
        self._token.undeclare()
        self._sub.undeclare()
        self._pub.undeclare()
        self._session.close()

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
