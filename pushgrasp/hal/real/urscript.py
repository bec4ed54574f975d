"""URScript text and the secondary-interface channel that sends it.

Commands are plain URScript (URScript manual): ``movej``, ``movel``, ``servoj``, ``stopj``,
``set_tool_digital_out``, ``write_output_float_register`` and the OnRobot URCap call
``rg_grip(width_mm, force_N)``. Everything sent is wrapped in one ``def ... end`` program; the
controller runs it at once and aborts whatever program was running, so one program is one motion.

The secondary interface (port 30002) also streams primary-protocol state packets to every client;
:class:`ScriptChannel` drains and discards them in a background thread (so the controller's send
buffer never fills) and notices a closed connection. ``dry_run`` logs the program at INFO level
instead of sending it.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from pushgrasp.hal.interfaces import HardwareError, HardwareTimeout, NotConnected
from pushgrasp.hal.real.rtde import ConnectionLost, close_socket

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------


def pose_to_vector(T: np.ndarray) -> np.ndarray:
    """4x4 pose -> UR pose vector ``[x, y, z, rx, ry, rz]`` (position m, rotation vector rad)."""
    T = np.asarray(T, dtype=np.float64)
    rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T[:3, :3]))
    return np.concatenate([T[:3, 3], rvec.reshape(3)])


def vector_to_pose(vector: Sequence[float] | np.ndarray) -> np.ndarray:
    """UR pose vector ``[x, y, z, rx, ry, rz]`` -> 4x4 pose."""
    p = np.asarray(vector, dtype=np.float64).reshape(6)
    R, _ = cv2.Rodrigues(np.ascontiguousarray(p[3:]))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p[:3]
    return T


# --------------------------------------------------------------------------------------------
# Script text
# --------------------------------------------------------------------------------------------


def _num(x: float) -> str:
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"URScript argument must be finite, got {x}")
    return f"{x:.6f}".rstrip("0").rstrip(".") if x != 0 else "0"


def fmt_joints(joints: Sequence[float] | np.ndarray) -> str:
    q = np.asarray(joints, dtype=np.float64).reshape(-1)
    if q.shape != (6,):
        raise ValueError(f"joint vector must have 6 values, got {q.shape[0]}")
    return "[" + ", ".join(_num(v) for v in q) + "]"


def fmt_pose(T_or_vector: np.ndarray | Sequence[float]) -> str:
    a = np.asarray(T_or_vector, dtype=np.float64)
    p = pose_to_vector(a) if a.shape == (4, 4) else a.reshape(6)
    return "p[" + ", ".join(_num(v) for v in p) + "]"


def movej(q: Sequence[float] | np.ndarray, a: float = 1.4, v: float = 1.05, t: float = 0.0,
          r: float = 0.0) -> str:
    """Joint move to joints ``q`` (6,) or, given a 4x4 pose, to that pose (IK on the robot)."""
    target = fmt_pose(q) if np.shape(q) == (4, 4) else fmt_joints(q)
    return f"movej({target}, a={_num(a)}, v={_num(v)}, t={_num(t)}, r={_num(r)})"


def movel(T: np.ndarray | Sequence[float], a: float = 1.2, v: float = 0.25, t: float = 0.0,
          r: float = 0.0) -> str:
    return f"movel({fmt_pose(T)}, a={_num(a)}, v={_num(v)}, t={_num(t)}, r={_num(r)})"


def servoj(q: Sequence[float] | np.ndarray, t: float, lookahead_time: float = 0.1,
           gain: float = 300) -> str:
    return (f"servoj({fmt_joints(q)}, 0, 0, {_num(t)}, {_num(lookahead_time)}, "
            f"{_num(gain)})")


def stopj(a: float = 3.0) -> str:
    return f"stopj({_num(a)})"


def zero_ftsensor() -> str:
    """Zero the controller's TCP force estimate (``actual_TCP_force``) where the arm is now."""
    return "zero_ftsensor()"


def set_tool_digital_out(n: int, value: bool) -> str:
    return f"set_tool_digital_out({int(n)}, {'True' if value else 'False'})"


def write_output_float_register(n: int, expression: str) -> str:
    return f"write_output_float_register({int(n)}, {expression})"


def write_output_integer_register(n: int, value: int) -> str:
    return f"write_output_integer_register({int(n)}, {int(value)})"


def rg_grip(width_m: float, force_n: float) -> str:
    """OnRobot URCap call (blocking): width in mm, force in N."""
    return f"rg_grip({_num(width_m * 1000.0)}, {_num(force_n)})"


def sleep(t: float) -> str:
    return f"sleep({_num(t)})"


def program(lines: Iterable[str], name: str = "pushgrasp_cmd") -> str:
    """Wrap statements into one URScript program ``def name(): ... end``."""
    if not name.isidentifier():
        raise ValueError(f"URScript program name must be an identifier, got {name!r}")
    body = "".join(f"  {line}\n" for line in lines)
    return f"def {name}():\n{body}end\n"


# --------------------------------------------------------------------------------------------
# Channel
# --------------------------------------------------------------------------------------------


class ScriptChannel:
    """TCP connection to the secondary interface that sends URScript programs.

    ``sent`` keeps every program sent (or, in dry run, logged) on this channel, newest last.
    """

    def __init__(self, host: str, port: int = 30002, connect_timeout: float = 2.0,
                 send_timeout: float = 1.0, dry_run: bool = False) -> None:
        self.host, self.port = host, int(port)
        self.connect_timeout, self.send_timeout = float(connect_timeout), float(send_timeout)
        self.dry_run = bool(dry_run)
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._error: HardwareError | None = None
        self.sent: list[str] = []
        self.bytes_sent = 0

    @property
    def is_connected(self) -> bool:
        return self.dry_run or (self._sock is not None and self._error is None)

    @property
    def error(self) -> HardwareError | None:
        """Why the controller's side of the channel failed (None while it is healthy)."""
        return self._error

    def connect(self) -> None:
        if self.dry_run or self._sock is not None:
            return
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        except TimeoutError:
            raise HardwareTimeout(f"URScript: no answer from {self.host}:{self.port} within "
                                  f"{self.connect_timeout} s") from None
        except OSError as exc:
            raise ConnectionLost(f"URScript: cannot connect to {self.host}:{self.port}: "
                                 f"{exc.strerror or exc} (check robot.host / robot.script_port)") \
                from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(0.1)
        self._sock, self._error = sock, None
        self._stop.clear()
        self._thread = threading.Thread(target=self._drain, args=(sock,), name="urscript-drain",
                                        daemon=True)
        self._thread.start()

    def disconnect(self) -> None:
        self._stop.set()
        sock, self._sock = self._sock, None
        close_socket(sock)
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=2.0)

    def _drain(self, sock: socket.socket) -> None:
        while not self._stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as exc:
                if not self._stop.is_set():
                    self._error = ConnectionLost(f"URScript connection to {self.host}:"
                                                 f"{self.port} failed: {exc}")
                return
            if not data:
                if not self._stop.is_set():
                    self._error = ConnectionLost(
                        f"URScript: the controller at {self.host}:{self.port} closed the "
                        "connection; reconnect with connect()")
                return

    def send(self, script: str) -> None:
        """Send one program (or log it in dry run). Raises if the channel is down."""
        if not script.endswith("\n"):
            script += "\n"
        if self.dry_run:
            log.info("dry run, URScript not sent to %s:%d:\n%s", self.host, self.port, script)
            self.sent.append(script)
            return
        if self._error is not None:
            raise self._error
        if self._sock is None:
            raise NotConnected(f"URScript channel to {self.host}:{self.port} is not connected")
        data = script.encode("utf-8")
        with self._lock:
            try:
                self._sock.sendall(data)
            except TimeoutError:
                raise HardwareTimeout(f"URScript: send to {self.host}:{self.port} blocked") \
                    from None
            except OSError as exc:
                raise ConnectionLost(f"URScript: send to {self.host}:{self.port} failed: {exc}") \
                    from None
        self.sent.append(script)
        self.bytes_sent += len(data)
