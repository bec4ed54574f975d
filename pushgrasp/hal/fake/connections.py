"""Loopback sockets of the fake controller: listening on a port, and one client connection.

It binds only to 127.0.0.1, on a given port or an OS-chosen one (0). A port that cannot be bound
is one line naming it and how to choose another.
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator

from pushgrasp.hal.real import rtde


def listen(port: int = 0, who: str = "fake controller") -> socket.socket:
    """A loopback listening socket on ``port`` (0: OS-chosen). SO_REUSEADDR lets a fixed
    port be bound again while connections of an earlier controller are in TIME_WAIT."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind(("127.0.0.1", port))
    except OSError as exc:
        s.close()
        raise OSError(exc.errno, f"{who}: cannot listen on 127.0.0.1:{port} "
                      f"({exc.strerror}); another controller or fake holds it: stop it or "
                      "pass port 0 for an OS-chosen port") from None
    s.listen(8)
    s.settimeout(0.1)
    return s


class ClientConnection:
    """One accepted client socket (RTDE, URScript or dashboard) and its RTDE state (recipes,
    started or paused)."""

    def __init__(self, sock: socket.socket, kind: str = "rtde") -> None:
        self.sock = sock
        self.kind = kind  # "rtde", "script" or "dashboard"
        self.lock = threading.Lock()
        self.alive = True
        self.output: rtde.Recipe | None = None
        self.divider = 1
        self.running = False
        self.inputs: dict[int, rtde.Recipe] = {}
        self.input_requests = 0  # input setup requests so far (the next recipe's id - 1)

    def send(self, data: bytes) -> bool:
        if not self.alive:
            return False
        with self.lock:
            try:
                self.sock.sendall(data)
                return True
            except OSError:
                self.close()
                return False

    def close(self) -> None:
        self.alive = False
        rtde.close_socket(self.sock)

    def chunks(self, stop: threading.Event, size: int = 65536) -> Iterator[bytes]:
        """Data as it arrives, until the peer closes, the socket fails, this connection is
        closed or ``stop`` is set (the socket's 0.1 s timeout bounds each wait)."""
        while not stop.is_set() and self.alive:
            try:
                data = self.sock.recv(size)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            yield data
