"""A userspace TCP proxy a test controls, to put faults on a real link on loopback.

``pause()`` stops forwarding in both directions while the connections stay open: the kernel
buffers fill and the senders stall, as on a silent partition (no FIN, no RST). ``resume()``
forwards again, backlog first. ``reset()`` sends RST on every connection and refuses new ones
(accepted, then reset) until ``resume()``. Threads only; every socket is closed by ``close()``.
"""

from __future__ import annotations

import select
import socket
import struct
import threading

POLL_S = 0.02


def _rst(sock: socket.socket) -> None:
    """Close with a RST instead of a FIN (SO_LINGER on, 0 s)."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    except OSError:
        pass
    sock.close()


class TcpProxy:
    """Forwards ``127.0.0.1:<port>`` (``port`` 0: a free one) to ``127.0.0.1:target_port``."""

    def __init__(self, target_port: int, port: int = 0) -> None:
        self.target = ("127.0.0.1", target_port)
        self._server = socket.create_server(("127.0.0.1", port))
        self.port = self._server.getsockname()[1]
        self._forwarding = threading.Event()
        self._forwarding.set()
        self._refusing = False
        self._closed = False
        self._lock = threading.Lock()
        self._conns: list[tuple[socket.socket, socket.socket]] = []
        self.accepted = 0  # connections accepted and forwarded
        threading.Thread(target=self._accept, daemon=True).start()

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self._server.accept()
            except OSError:
                return
            if self._refusing:
                _rst(client)
                continue
            try:
                upstream = socket.create_connection(self.target, timeout=1.0)
            except OSError:
                _rst(client)
                continue
            for s in (client, upstream):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.settimeout(None)
            with self._lock:
                self._conns.append((client, upstream))
                self.accepted += 1
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while not self._closed:
                if not self._forwarding.wait(POLL_S):
                    continue  # paused: read nothing, so the sender's buffers fill
                ready, _, _ = select.select([src], [], [], POLL_S)
                if not ready:
                    continue
                data = src.recv(65536)
                if not data:
                    break
                dst.sendall(data)
        except (OSError, ValueError):
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def pause(self) -> None:
        self._forwarding.clear()

    def resume(self) -> None:
        self._refusing = False
        self._forwarding.set()

    def reset(self) -> None:
        """RST every open connection and refuse new ones until :meth:`resume`."""
        self._refusing = True
        with self._lock:
            conns, self._conns = self._conns, []
        for pair in conns:
            for s in pair:
                _rst(s)

    def close(self) -> None:
        self._closed = True
        self._forwarding.set()
        self._server.close()
        self.reset()
