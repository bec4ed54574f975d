"""Client of the UR dashboard server (TCP port 29999): power, brakes, program, stop recovery.

The dashboard server speaks lines of text: the client sends one command ending in ``\\n`` and
reads one reply line. On connecting, the controller greets with
``Connected: Universal Robots Dashboard Server``. The reply strings below are the controller's
(UR dashboard server manual, e-Series 5.x); each method checks its reply and raises
:class:`DashboardError` quoting what the controller said, so a refusal is never mistaken for
success. Every read and write has a deadline (``timeout``): a silent controller raises
:class:`~pushgrasp.hal.interfaces.HardwareTimeout`, a closed connection
:class:`~pushgrasp.hal.real.rtde.ConnectionLost`.

After a protective stop UR requires 5 s before it may be unlocked
(:data:`PROTECTIVE_STOP_WAIT`); before that :meth:`DashboardClient.unlock_protective_stop`
returns False with the controller's "Cannot unlock protective stop until 5s after
occurrence ..." reply. Inspecting the cause first is the operator's job
(:meth:`pushgrasp.hal.real.arm.UR5Arm.recover_protective_stop` asks).
"""

from __future__ import annotations

import socket
import time

from pushgrasp.hal.interfaces import HardwareError, HardwareTimeout, NotConnected
from pushgrasp.hal.real.rtde import ConnectionLost, close_socket

DEFAULT_PORT = 29999
WELCOME = "Connected: Universal Robots Dashboard Server"
#: UR's rule: a protective stop can be unlocked 5 s after it occurred, not earlier.
PROTECTIVE_STOP_WAIT = 5.0
#: Longest reply line accepted (the controller's are under 200 characters).
MAX_LINE = 4096

#: Dashboard names of the robot modes (``robotmode``), by RTDE ``robot_mode`` code.
ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING",
               3: "POWER_OFF", 4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING",
               8: "UPDATING_FIRMWARE"}
#: Dashboard names of the safety modes / statuses (``safetymode``, ``safetystatus``).
SAFETY_STATUSES = {1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 4: "RECOVERY",
                   5: "SAFEGUARD_STOP", 6: "SYSTEM_EMERGENCY_STOP", 7: "ROBOT_EMERGENCY_STOP",
                   8: "VIOLATION", 9: "FAULT", 10: "VALIDATE_JOINT_ID",
                   11: "UNDEFINED_SAFETY_MODE", 12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
                   13: "SYSTEM_THREE_POSITION_ENABLING_STOP"}

# Replies of the commands used here.
POWERING_ON = "Powering on"
POWERING_OFF = "Powering off"
BRAKE_RELEASING = "Brake releasing"
STARTING_PROGRAM = "Starting program"
STOPPED = "Stopped"
PAUSING_PROGRAM = "Pausing program"
LOADING_PROGRAM = "Loading program: "
FILE_NOT_FOUND = "File not found: "
UNLOCKING = "Protective stop releasing"
UNLOCK_TOO_EARLY = ("Cannot unlock protective stop until 5s after occurrence. Always inspect "
                    "cause of protective stop before unlocking")
CLOSING_SAFETY_POPUP = "closing safety popup"
CLOSING_POPUP = "closing popup"
FAILED = "Failed to execute: "
NOT_UNDERSTOOD = "could not understand: "
DISCONNECTED = "Disconnected"


class DashboardError(HardwareError):
    """The dashboard server refused a command or answered something unexpected."""


def _code(names: dict[int, str], name: str, what: str) -> int:
    for code, n in names.items():
        if n == name:
            return code
    raise DashboardError(f"dashboard: unknown {what} {name!r} in the controller's reply")


class DashboardClient:
    """Line-based client of the dashboard server; ``with DashboardClient(host) as d: ...``."""

    def __init__(self, host: str, port: int = DEFAULT_PORT, timeout: float = 2.0,
                 connect_timeout: float = 2.0) -> None:
        self.host, self.port = host, int(port)
        self.timeout, self.connect_timeout = float(timeout), float(connect_timeout)
        self._sock: socket.socket | None = None
        self._buffer = b""

    # -- connection -------------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        return self._sock is not None

    def connect(self) -> None:
        """Connect and read the controller's greeting (a no-op when connected)."""
        if self._sock is not None:
            return
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        except TimeoutError:
            raise HardwareTimeout(f"dashboard: no answer from {self.host}:{self.port} within "
                                  f"{self.connect_timeout} s (robot off or wrong robot.host)") \
                from None
        except OSError as exc:
            raise ConnectionLost(f"dashboard: cannot connect to {self.host}:{self.port}: "
                                 f"{exc.strerror or exc} (check robot.host / "
                                 "robot.dashboard_port)") from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock, self._buffer = sock, b""
        try:
            greeting = self._read_line()
        except BaseException:
            self.disconnect()
            raise
        if not greeting.startswith(WELCOME):
            self.disconnect()
            raise DashboardError(f"{self.host}:{self.port} is not a UR dashboard server: it "
                                 f"greeted with {greeting[:80]!r}")

    def disconnect(self) -> None:
        sock, self._sock = self._sock, None
        close_socket(sock)

    def __enter__(self) -> DashboardClient:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()

    # -- one command ----------------------------------------------------------------------------

    def _read_line(self) -> str:
        sock = self._sock
        if sock is None:
            raise NotConnected(f"dashboard client for {self.host}:{self.port} is not connected; "
                               "call connect() first")
        deadline = time.monotonic() + self.timeout
        while b"\n" not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise HardwareTimeout(f"dashboard: no reply from {self.host}:{self.port} within "
                                      f"{self.timeout} s")
            if len(self._buffer) > MAX_LINE:
                raise DashboardError(f"dashboard: reply longer than {MAX_LINE} bytes without a "
                                     "newline: not a dashboard server")
            sock.settimeout(remaining)
            try:
                data = sock.recv(4096)
            except TimeoutError:
                continue
            except OSError as exc:
                self.disconnect()
                raise ConnectionLost(f"dashboard connection to {self.host}:{self.port} failed: "
                                     f"{exc}") from None
            if not data:
                self.disconnect()
                raise ConnectionLost(f"dashboard: {self.host}:{self.port} closed the connection")
            self._buffer += data
        line, self._buffer = self._buffer.split(b"\n", 1)
        return line.decode("utf-8", "replace").rstrip("\r")

    def command(self, text: str) -> str:
        """Send one command line and return the reply line."""
        if "\n" in text or "\r" in text:
            raise ValueError(f"a dashboard command is one line, got {text!r}")
        if self._sock is None:
            raise NotConnected(f"dashboard client for {self.host}:{self.port} is not connected; "
                               "call connect() first")
        self._sock.settimeout(self.timeout)
        try:
            self._sock.sendall(text.encode("utf-8") + b"\n")
        except TimeoutError:
            raise HardwareTimeout(f"dashboard: sending to {self.host}:{self.port} blocked for "
                                  f"{self.timeout} s") from None
        except OSError as exc:
            self.disconnect()
            raise ConnectionLost(f"dashboard: send to {self.host}:{self.port} failed: {exc}") \
                from None
        return self._read_line()

    def _expect(self, text: str, reply: str) -> str:
        got = self.command(text)
        if not got.startswith(reply):
            raise DashboardError(f"dashboard refused {text!r}: the controller said {got!r}")
        return got

    # -- commands -------------------------------------------------------------------------------

    def power_on(self) -> None:
        self._expect("power on", POWERING_ON)

    def power_off(self) -> None:
        self._expect("power off", POWERING_OFF)

    def brake_release(self) -> None:
        self._expect("brake release", BRAKE_RELEASING)

    def robot_mode(self) -> int:
        """RTDE ``robot_mode`` code of the ``robotmode`` reply (7 = running)."""
        name = self._expect("robotmode", "Robotmode: ").split(": ", 1)[1].strip()
        return _code(ROBOT_MODES, name, "robot mode")

    def safety_status(self) -> int:
        """Safety status code of the ``safetystatus`` reply (1 = normal, 3 = protective stop)."""
        name = self._expect("safetystatus", "Safetystatus: ").split(": ", 1)[1].strip()
        return _code(SAFETY_STATUSES, name, "safety status")

    def program_state(self) -> tuple[str, str]:
        """(``STOPPED`` / ``PLAYING`` / ``PAUSED``, loaded program name)."""
        got = self.command("programState")
        state, _, name = got.partition(" ")
        if state not in ("STOPPED", "PLAYING", "PAUSED"):
            raise DashboardError(f"dashboard: unexpected programState reply {got!r}")
        return state, name

    def load(self, program: str) -> None:
        """Load a program file (``.urp``) of the controller."""
        if not program or "\n" in program:
            raise ValueError(f"program file name must be one non-empty line, got {program!r}")
        self._expect(f"load {program}", LOADING_PROGRAM)

    def play(self) -> None:
        self._expect("play", STARTING_PROGRAM)

    def stop(self) -> None:
        self._expect("stop", STOPPED)

    def pause(self) -> None:
        self._expect("pause", PAUSING_PROGRAM)

    def unlock_protective_stop(self) -> bool:
        """True when the controller releases the stop; False when it is too early (UR's 5 s
        rule). Anything else raises :class:`DashboardError`."""
        got = self.command("unlock protective stop")
        if got.startswith(UNLOCKING):
            return True
        if got.startswith("Cannot unlock protective stop"):
            return False
        raise DashboardError(f"dashboard refused to unlock the protective stop: {got!r}")

    def close_safety_popup(self) -> None:
        self._expect("close safety popup", CLOSING_SAFETY_POPUP)
