"""Small network helpers for tests and benchmarks: free loopback ports and their endpoints."""

from __future__ import annotations

import socket


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free on ``host`` a moment ago (bind to port 0, then release it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def loopback_endpoint(port: int, protocol: str = "tcp") -> str:
    """The Zenoh endpoint ``<protocol>/127.0.0.1:PORT`` (``tcp`` or ``tls``)."""
    if not 0 < port < 65536:
        raise ValueError(f"port must be in 1..65535, got {port}")
    if protocol not in ("tcp", "tls"):
        raise ValueError(f"protocol must be tcp or tls, got {protocol!r}")
    return f"{protocol}/127.0.0.1:{port}"
