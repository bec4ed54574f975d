"""A fake UR5 controller on loopback: RTDE, URScript text and a dashboard server.

For tests, for trying the real adapter without a robot, and for other UR clients (SDU Robotics'
``ur_rtde`` connects unmodified to ``--standard-ports``)::

    python -m pushgrasp.hal.real.fake_controller                   # OS-chosen ports, printed
    python -m pushgrasp.hal.real.fake_controller --standard-ports  # 30004, 30002, 29999

    with FakeURController() as fake:                   # or FakeURController(**STANDARD_PORTS)
        cfg = RealConfig(host="127.0.0.1", rtde_port=fake.rtde_port,
                         script_port=fake.script_port, dashboard_port=fake.dashboard_port)

What it does:

* **RTDE** (protocol 2), as an e-Series controller of software ``version`` (5.11.1): V, v, O, I,
  S, P, U both ways, M. It serves every output and input field of UR's RTDE guide
  (``rtde.OUTPUT_FIELDS``/``INPUT_FIELDS``; fields it does not model read as zero) and answers
  ``NOT_FOUND`` for other names, ``IN_USE`` for inputs another connection holds. Name lists
  may end with a comma (``a,b,``), as a controller accepts. *Input recipe ids*: every input
  setup request on a connection takes the next id (1, 2, 3, ...), whether it is accepted or
  refused (a refused one answers id 0), so a client that numbers its requests, as ``ur_rtde``
  does, always writes the recipe it meant. A data package for an unknown recipe or of the
  wrong size is refused with an RTDE text message; a corrupt byte stream closes that
  connection. State streams at ``rate`` Hz (500 by default) divided down to each recipe's
  frequency; the controller ``timestamp`` advances by exactly ``1/rate`` per tick, so a
  receiver can count lost packages. Inputs applied: standard, configurable and tool digital
  outputs (masked), standard analog outputs (ratio to 0-10 V or 4-20 mA), the speed slider;
  registers are kept and read back. ``robot_status_bits`` says power on / program running.
* **URScript** (secondary-interface port): ``def name(): ... end`` programs, or single lines,
  each replacing the running program as on a real controller, and refused unless the robot is
  running (powered, brakes released) and not stopped. The RTDE speed slider
  (``speed_slider_mask``/``speed_slider_fraction``) scales program time. One statement per
  line; the statements understood are ``movej`` (joint or pose target, trapezoidal profile, ``t``
  honoured), ``movel`` (straight line in the base frame, solved with the package's IK each
  tick), ``servoj`` (tracks the target over ``t`` seconds), ``stopj``/``stopl``, ``sleep``,
  ``sync``, ``set_tool_digital_out``, ``set_digital_out``, ``set_standard_digital_out``,
  ``set_configurable_digital_out``, ``write_output_{float,integer,boolean}_register``,
  ``set_tcp``, ``textmsg``, ``zero_ftsensor`` and the OnRobot ``rg_grip(width_mm, force_N,
  ...)`` with ``rg_get_width()`` as an expression. Anything else is a script error: the
  program does not run and the error is logged, kept in ``errors`` and sent as an RTDE text
  message.
* **Dashboard server** (:mod:`~pushgrasp.hal.real.fake_dashboard`): power, brakes, modes,
  program files (``programs``), play/pause/stop, protective-stop unlock after ``unlock_wait``
  (UR: 5 s), popups, with the controller's reply strings.
* **RG2** (:class:`FakeRG2`): width moves at ``speed`` toward the commanded width (tool
  digital output 0: high closes, low opens; or ``rg_grip``); closing stops at
  ``object_width`` if one is set (an object between the fingers). The width is reported as a
  voltage on ``tool_analog_input0``, mapped with the same defaults as
  :class:`~pushgrasp.hal.real.config.GripperConfig`.
* **Contact**: ``contact_surface_z`` puts a horizontal surface under the tool; pressing below
  it shows in ``actual_TCP_force`` (a spring, with an optional ``force_bias`` offset), which
  ``zero_ftsensor()`` zeroes, as on a controller.
* **Faults**: :meth:`drop_connections`, :meth:`protective_stop`, :meth:`emergency_stop`
  (cleared with :meth:`clear_stop`, the pendant), :meth:`inject_garbage`, :meth:`stall`
  (silent stream and no replies, or an arm that stops moving), and :meth:`fault_during_motion`
  to fire one of them a given time after the next motion program starts.

It binds only to 127.0.0.1, on the given ports or OS-chosen ones (0, the default).
Kinematics: ``pushgrasp.kinematics.dh.fk`` and ``ik.ik_nearest``. It keeps every received
program in ``scripts`` and a trace of joint positions (every tick) in ``trace`` for tests.
"""

from __future__ import annotations

import argparse
import ast
import gc
import logging
import math
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.config import GripperConfig
from pushgrasp.hal.real.fake_dashboard import FakeDashboardServer
from pushgrasp.hal.real.urscript import pose_to_vector, vector_to_pose
from pushgrasp.kinematics import dh, ik

log = logging.getLogger(__name__)

#: A comfortable start pose (rad): elbow up, tool pointing down, above the workspace.
DEFAULT_Q0 = np.array([0.0, -1.9, 1.9, -1.571, -1.571, 0.0])

#: Reported by 'v': an e-Series software version, the controllers that stream RTDE at 500 Hz.
#: The fake serves every RTDE field UR's guide lists for it (``rtde.OUTPUT_FIELDS``).
CONTROLLER_VERSION = (5, 11, 1, 108318)

#: UR's standard ports, for ``FakeURController(**STANDARD_PORTS)``.
STANDARD_PORTS = {"rtde_port": 30004, "script_port": 30002, "dashboard_port": 29999}


class ScriptError(Exception):
    """A URScript program the fake cannot run (parse error, unknown function, bad args)."""


class _Pose(list):
    """A ``p[...]`` value."""


# --------------------------------------------------------------------------------------------
# RG2
# --------------------------------------------------------------------------------------------


@dataclass
class FakeRG2:
    width: float = 0.110
    target: float = 0.110
    max_width: float = 0.110
    speed: float = 0.16  # m/s
    object_width: float | None = None
    volts_closed: float = GripperConfig.volts_closed
    volts_open: float = GripperConfig.volts_open
    commands: list[tuple[str, float]] = field(default_factory=list)

    def command(self, width: float) -> None:
        self.target = float(np.clip(width, 0.0, self.max_width))
        self.commands.append(("width", self.target))

    @property
    def moving(self) -> bool:
        return abs(self._goal() - self.width) > 1e-9

    def _goal(self) -> float:
        goal = self.target
        if self.object_width is not None and goal < self.object_width <= self.width + 1e-12:
            goal = self.object_width
        return goal

    def step(self, dt: float) -> None:
        goal = self._goal()
        step = self.speed * dt
        self.width += float(np.clip(goal - self.width, -step, step))

    @property
    def volts(self) -> float:
        span = self.volts_open - self.volts_closed
        return self.volts_closed + span * self.width / self.max_width


# --------------------------------------------------------------------------------------------
# URScript interpretation
# --------------------------------------------------------------------------------------------


def _trapezoid(distance: float, v: float, a: float, t: float = 0.0) -> tuple[float, Callable]:
    """Duration and s(tau) in [0, distance] of a trapezoidal (or triangular) profile."""
    if distance <= 1e-12:
        return 0.0, lambda tau: distance
    v, a = max(float(v), 1e-6), max(float(a), 1e-6)
    if t > 0:  # fixed duration: lowest cruise speed that makes it with acceleration a
        disc = (a * t) ** 2 - 4 * a * distance
        v = (a * t - math.sqrt(disc)) / 2 if disc >= 0 else 2 * distance / t
        a = max(a, v * v / max(distance, 1e-12))
    if v * v / a > distance:  # triangular
        v = math.sqrt(distance * a)
    ta = v / a
    duration = distance / v + ta

    def s(tau: float) -> float:
        tau = min(max(tau, 0.0), duration)
        if tau < ta:
            return 0.5 * a * tau * tau
        if tau > duration - ta:
            r = duration - tau
            return distance - 0.5 * a * r * r
        return 0.5 * a * ta * ta + v * (tau - ta)

    return duration, s


_ALLOWED_BINOPS = {ast.Add: lambda x, y: x + y, ast.Sub: lambda x, y: x - y,
                   ast.Mult: lambda x, y: x * y, ast.Div: lambda x, y: x / y}


def parse_program(text: str) -> list[tuple[str, list[ast.Call]]]:
    """Split received text into programs ``(name, statements)``; raises :class:`ScriptError`."""
    programs: list[tuple[str, list[ast.Call]]] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        raw = lines[i].split("#", 1)[0].rstrip()
        i += 1
        if not raw.strip():
            continue
        stripped = raw.strip()
        if stripped.startswith("def "):
            header = stripped[4:]
            if not header.endswith(":") or "(" not in header:
                raise ScriptError(f"line {i}: bad program header {stripped!r}")
            name = header.split("(", 1)[0].strip()
            body: list[ast.Call] = []
            while True:
                if i >= len(lines):
                    raise ScriptError(f"program {name!r} has no closing 'end'")
                line = lines[i].split("#", 1)[0].strip()
                i += 1
                if line == "end":
                    break
                if line:
                    body.append(_parse_statement(line, i))
            programs.append((name, body))
        else:
            programs.append(("line", [_parse_statement(stripped, i)]))
    return programs


# CPython 3.11's AST builder checks its recursion depth before and after converting a tree and
# raises SystemError ("AST constructor recursion depth mismatch") when other Python code ran in
# between on the same thread: a garbage collection started there runs finalizers (a MuJoCo
# renderer's __del__, say) in the middle. The fake's threads therefore parse one at a time with
# the collector paused.
_PARSE_LOCK = threading.Lock()


def _ast_parse(line: str) -> ast.expr:
    with _PARSE_LOCK:
        collecting = gc.isenabled()
        gc.disable()
        try:
            return ast.parse(line, mode="eval").body
        finally:
            if collecting:
                gc.enable()


def _parse_statement(line: str, lineno: int) -> ast.Call:
    try:
        node = _ast_parse(line)
    except SyntaxError:
        raise ScriptError(f"line {lineno}: cannot parse {line!r} (the fake runs one function "
                          "call per line)") from None
    if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
        raise ScriptError(f"line {lineno}: expected a function call, got {line!r}")
    return node


@dataclass
class _Program:
    name: str
    statements: list[ast.Call]
    runner: Iterator[None] | None = None
    started_at: float = 0.0
    moves: bool = False


def _field_names(payload: bytes) -> list[str]:
    """Field names of an ``O``/``I`` request: comma-separated ASCII, a trailing comma allowed
    (as a controller does; ur_rtde ends every list with one). Empty or non-ASCII names stay in
    the list, so they come back ``NOT_FOUND`` at their position."""
    text = payload.decode("ascii", "replace")
    names = text.split(",")
    if len(names) > 1 and names[-1] == "":
        names.pop()
    return [] if names == [""] else names


# --------------------------------------------------------------------------------------------
# Connections
# --------------------------------------------------------------------------------------------


class _Conn:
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


# --------------------------------------------------------------------------------------------
# The controller
# --------------------------------------------------------------------------------------------


class FakeURController(FakeDashboardServer):
    """Loopback fake UR5 controller (see module docstring)."""

    def __init__(self, rate: float = 500.0, q0: np.ndarray | None = None,
                 rg2: FakeRG2 | None = None, trace_length: int = 200_000,
                 version: tuple[int, int, int, int] = CONTROLLER_VERSION,
                 rtde_port: int = 0, script_port: int = 0, dashboard_port: int = 0,
                 powered: bool = True, programs: dict[str, str] | None = None,
                 unlock_wait: float = 5.0) -> None:
        for name, port in (("rtde_port", rtde_port), ("script_port", script_port),
                           ("dashboard_port", dashboard_port)):
            if not 0 <= int(port) <= 65535:
                raise ValueError(f"{name}={port} is not a TCP port (0 = OS-chosen, 1..65535)")
        self.rate = float(rate)
        self.version = tuple(int(v) for v in version)
        self.dt = 1.0 / self.rate
        self.q = np.array(DEFAULT_Q0 if q0 is None else q0, dtype=np.float64)
        self.qd = np.zeros(6)
        self.target_q = self.q.copy()
        self.rg2 = rg2 or FakeRG2()
        self.robot_mode = rtde.ROBOT_MODE_RUNNING if powered else rtde.ROBOT_MODE_POWER_OFF
        self.safety_mode = 1
        #: Controller time and ``time.monotonic()`` of the last protective stop. UR's 5 s unlock
        #: rule counts real time, as a controller's clock does: the simulated controller time
        #: falls behind on a starved machine.
        self.protective_stop_at: float | None = None
        self.protective_stop_wall: float | None = None
        self.unlock_wait = float(unlock_wait)  # UR: 5 s (lower it only to shorten tests)
        #: Programs the dashboard can ``load`` (file name -> URScript text) and the loaded one.
        self.program_files: dict[str, str] = dict(programs or {})
        self.loaded_program: str | None = None
        #: Accepted output recipes, in order: (frequency Hz, field names).
        self.output_setups: list[tuple[float, tuple[str, ...]]] = []
        #: Every dashboard command received, in order, and popups shown.
        self.dashboard_log: list[str] = []
        self.dashboard_times: list[float] = []  # time.monotonic() of each, for tests
        self.popups: list[str] = []
        self.analog_out = np.zeros(2)  # standard analog outputs, mA or V (analog_io_types)
        self.analog_out_voltage = [False, False]
        self.runtime_state = rtde.RUNTIME_STOPPED
        self.speed_scaling = 1.0
        self.digital_out = 0  # bits 0-7 standard, 8-15 configurable, 16-17 tool
        self.float_registers = np.zeros(48)
        self.int_registers = np.zeros(48, dtype=np.int64)
        self.bool_registers = 0
        self.input_values: dict[str, object] = {}
        #: A horizontal surface the tool flange presses on (``actual_TCP_force``): base z (m) of
        #: the surface, None for free space; the force is ``contact_stiffness`` (N/m) times how
        #: far tool0 lies below it, pointing up, plus ``force_bias`` (N, the estimate's offset,
        #: removed by ``zero_ftsensor()``). The surface does not stop the arm.
        self.contact_surface_z: float | None = None
        self.contact_stiffness = 20_000.0
        self.force_bias = np.zeros(3)
        self._force_zero = np.zeros(3)
        self.timestamp = 0.0
        self.ticks = 0
        self.scripts: list[str] = []
        self.errors: list[str] = []
        self.messages: list[str] = []
        self.programs_started = 0
        #: (controller time, kind, value): "program" (name), "rg2" (commanded width, m),
        #: "fault" (kind), in order.
        self.events: list[tuple[float, str, object]] = []
        self.trace: deque[tuple[float, np.ndarray]] = deque(maxlen=trace_length)
        self._program: _Program | None = None
        self._phase = 0.0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._rtde_conns: list[_Conn] = []
        self._script_conns: list[_Conn] = []
        self._dashboard_conns: list[_Conn] = []
        self._claimed_inputs: dict[str, _Conn] = {}
        self._stall_stream = False
        self._stall_motion = False
        self._pending_fault: tuple[str, float] | None = None
        self._rtde_server: socket.socket | None = None
        self._script_server: socket.socket | None = None
        self._dashboard_server: socket.socket | None = None
        self._requested_ports = (int(rtde_port), int(script_port), int(dashboard_port))
        self.rtde_port = 0
        self.script_port = 0
        self.dashboard_port = 0

    # -- lifecycle ------------------------------------------------------------------------

    def start(self) -> FakeURController:
        if self._rtde_server is not None:
            return self
        self._stop.clear()
        servers = []
        try:
            for port in self._requested_ports:
                servers.append(self._listen(port))
        except BaseException:
            for srv in servers:
                srv.close()
            raise
        self._rtde_server, self._script_server, self._dashboard_server = servers
        self.rtde_port, self.script_port, self.dashboard_port = (
            srv.getsockname()[1] for srv in servers)
        for target, name in ((self._accept_loop_rtde, "fake-ur-rtde-accept"),
                             (self._accept_loop_script, "fake-ur-script-accept"),
                             (self._accept_loop_dashboard, "fake-ur-dashboard-accept"),
                             (self._physics_loop, "fake-ur-physics")):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        return self

    @staticmethod
    def _listen(port: int = 0) -> socket.socket:
        """A loopback listening socket on ``port`` (0: OS-chosen). SO_REUSEADDR lets a fixed
        port be bound again while connections of an earlier fake are in TIME_WAIT."""
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            s.close()
            raise OSError(exc.errno, f"fake controller: cannot listen on 127.0.0.1:{port} "
                          f"({exc.strerror}); another controller or fake holds it: stop it or "
                          "pass port 0 for an OS-chosen port") from None
        s.listen(8)
        s.settimeout(0.1)
        return s

    def close(self) -> None:
        """Stop every thread and close every socket (bounded)."""
        self._stop.set()
        for s in (self._rtde_server, self._script_server, self._dashboard_server):
            if s is not None:
                s.close()
        self._rtde_server = self._script_server = self._dashboard_server = None
        self.drop_connections()
        for th in self._threads:
            th.join(timeout=2.0)
        self._threads = []

    def __enter__(self) -> FakeURController:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _spawn(self, target: Callable, *args, name: str) -> None:
        th = threading.Thread(target=target, args=args, name=name, daemon=True)
        th.start()
        self._threads = [t for t in self._threads if t.is_alive()] + [th]

    # -- fault injection --------------------------------------------------------------------

    def drop_connections(self) -> None:
        """Close every client connection (RTDE, URScript, dashboard); the program keeps running.

        URScript connections close first: a client learns of the drop from its RTDE stream, and
        a command it then sends (a stopj) must find the script channel already gone, as it would
        when the network to a real controller goes down."""
        with self._lock:
            conns = self._script_conns + self._dashboard_conns + self._rtde_conns
            self._rtde_conns, self._script_conns, self._dashboard_conns = [], [], []
            self._claimed_inputs.clear()
        for c in conns:
            c.close()

    def protective_stop(self) -> None:
        """Protective stop: the arm halts, the program pauses."""
        with self._lock:
            self.safety_mode = 3
            self.protective_stop_at = self.timestamp
            self.protective_stop_wall = time.monotonic()
            self._halt(rtde.RUNTIME_PAUSED)

    def emergency_stop(self) -> None:
        """Robot emergency stop: the arm halts, the program stops."""
        with self._lock:
            self.safety_mode = 7
            self._halt(rtde.RUNTIME_STOPPED)

    def clear_stop(self) -> None:
        """What a person does on the pendant: unlock the stop; no program is running."""
        with self._lock:
            self.safety_mode = 1
            self.robot_mode = rtde.ROBOT_MODE_RUNNING
            self.runtime_state = rtde.RUNTIME_STOPPED

    def stall(self, stream: bool = True, motion: bool = False) -> None:
        """``stream``: send no state and answer no request (a silent controller).
        ``motion``: programs run but the arm does not move (stuck)."""
        with self._lock:
            self._stall_stream, self._stall_motion = bool(stream), bool(motion)

    def resume(self) -> None:
        self.stall(False, False)

    def inject_garbage(self, n: int = 64, seed: int = 0, data: bytes | None = None) -> None:
        """Send ``data`` (default: ``n`` random bytes) on every RTDE connection."""
        payload = data if data is not None else np.random.default_rng(seed).bytes(n)
        for c in list(self._rtde_conns):
            c.send(payload)

    def fault_during_motion(self, kind: str, after: float = 0.1) -> None:
        """Fire ``kind`` (``drop``, ``protective_stop``, ``emergency_stop``, ``garbage``,
        ``stall``, ``stall_motion``) ``after`` seconds into the next program that moves."""
        if kind not in ("drop", "protective_stop", "emergency_stop", "garbage", "stall",
                        "stall_motion"):
            raise ValueError(f"unknown fault kind {kind!r}")
        with self._lock:
            self._pending_fault = (kind, float(after))

    def _fire(self, kind: str) -> None:
        log.info("fake controller: injecting fault %s", kind)
        self.events.append((self.timestamp, "fault", kind))
        if kind == "drop":
            self.drop_connections()
        elif kind == "protective_stop":
            self.protective_stop()
        elif kind == "emergency_stop":
            self.emergency_stop()
        elif kind == "garbage":
            self.inject_garbage()
        elif kind == "stall":
            self.stall(stream=True)
        elif kind == "stall_motion":
            self.stall(stream=False, motion=True)

    def _halt(self, runtime_state: int) -> None:
        self._program = None
        self.qd[:] = 0.0
        self.target_q = self.q.copy()
        self.runtime_state = runtime_state

    # -- state ----------------------------------------------------------------------------

    def trace_since(self, t0: float = -1.0) -> list[tuple[float, np.ndarray]]:
        """A copy of the joint trace ``(controller time, q)`` after ``t0`` (thread-safe)."""
        with self._lock:
            return [(t, q) for t, q in self.trace if t > t0]

    @property
    def tcp_pose(self) -> np.ndarray:
        """Pose of tool0 in base (4x4) at the current joints."""
        return dh.fk(self.q)

    def _raw_force(self) -> np.ndarray:
        """Force (N, base) on the tool from ``contact_surface_z``, plus ``force_bias``."""
        f = np.array(self.force_bias, dtype=np.float64)
        if self.contact_surface_z is not None:
            depth = self.contact_surface_z - float(dh.fk(self.q)[2, 3])
            f[2] += self.contact_stiffness * max(depth, 0.0)
        return f

    def _field(self, name: str) -> object:
        """The value of output field ``name`` now (fields the fake does not model: zero)."""
        if name == "timestamp":
            return self.timestamp
        if name in ("actual_q", "target_q"):
            return self.q if name == "actual_q" else self.target_q
        if name in ("actual_qd", "target_qd"):
            return self.qd
        if name in ("actual_TCP_pose", "target_TCP_pose"):
            return pose_to_vector(dh.fk(self.q))
        if name == "actual_TCP_force":
            return np.r_[self._raw_force() - self._force_zero, 0.0, 0.0, 0.0]
        if name == "robot_mode":
            return self.robot_mode
        if name == "joint_mode":  # 253 JOINT_RUNNING_MODE, 239 JOINT_POWER_OFF_MODE
            return np.full(6, 253 if self.robot_mode == rtde.ROBOT_MODE_RUNNING else 239)
        if name in ("safety_mode", "safety_status"):
            return self.safety_mode
        if name == "safety_status_bits":
            return {1: 1, 2: 2, 3: 4 | 1 << 10, 4: 8, 5: 16 | 1 << 10,
                    6: 1 << 5 | 1 << 7 | 1 << 10, 7: 1 << 6 | 1 << 7 | 1 << 10}.get(
                self.safety_mode, 1 << 9 | 1 << 10)
        if name == "robot_status_bits":
            powered = self.robot_mode in (rtde.ROBOT_MODE_POWER_ON, rtde.ROBOT_MODE_IDLE, 6,
                                          rtde.ROBOT_MODE_RUNNING)
            playing = self.runtime_state == rtde.RUNTIME_PLAYING
            return (rtde.ROBOT_STATUS_POWER_ON if powered else 0) | \
                (rtde.ROBOT_STATUS_PROGRAM_RUNNING if playing else 0)
        if name == "runtime_state":
            return self.runtime_state
        if name in ("speed_scaling", "target_speed_fraction"):
            return self.speed_scaling
        if name == "actual_digital_output_bits":
            return self.digital_out
        if name == "tool_analog_input0":
            return self.rg2.volts
        if name == "analog_io_types":  # bits 2, 3: standard analog outputs 0, 1 in volts
            return sum(1 << (2 + k) for k in range(2) if self.analog_out_voltage[k])
        if name in ("standard_analog_output0", "standard_analog_output1"):
            return float(self.analog_out[int(name[-1])])
        if name == "tool_output_voltage":
            return 24
        if name == "actual_tool_accelerometer":  # gravity, tool z down (m/s^2)
            return np.array([0.0, 0.0, 9.82])
        if name == "output_bit_registers0_to_31":
            return self.bool_registers & 0xFFFFFFFF
        if name == "output_bit_registers32_to_63":
            return self.bool_registers >> 32 & 0xFFFFFFFF
        if name.startswith("output_bit_register_"):
            return bool(self.bool_registers >> int(name.rsplit("_", 1)[1]) & 1)
        if name.startswith("output_double_register_"):
            return self.float_registers[int(name.rsplit("_", 1)[1])]
        if name.startswith("output_int_register_"):
            return self.int_registers[int(name.rsplit("_", 1)[1])]
        if name in self.input_values:
            return self.input_values[name]
        type_name = rtde.OUTPUT_FIELDS[name]
        if type_name in rtde.VECTOR_TYPES:
            return np.zeros(int(rtde.TYPE_FORMATS[type_name][0]))
        return 0

    # -- physics ----------------------------------------------------------------------------

    def _physics_loop(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            self._tick()
            next_t += self.dt
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -0.02:  # overloaded machine: catch up at most 10 ticks, then resync
                next_t = time.monotonic()

    def _tick(self) -> None:
        sends: list[tuple[_Conn, bytes]] = []
        with self._lock:
            self.ticks += 1
            self.timestamp = self.ticks * self.dt
            q_prev = self.q.copy()
            prog = self._program
            # the speed slider scales program time: a program step every 1/speed_scaling ticks
            self._phase = min(self._phase + self.speed_scaling, 1.0) if prog is not None else 0.0
            if prog is not None and not self._stall_motion and self._phase >= 1.0 - 1e-9:
                self._phase -= 1.0
                try:
                    next(prog.runner)
                except StopIteration:
                    if self._program is prog:
                        self._program = None
                        self.runtime_state = rtde.RUNTIME_STOPPED
                except Exception as exc:  # a script error stops the program, never the fake
                    self._script_error(f"program {prog.name}: {exc}")
                    if self._program is prog:
                        self._halt(rtde.RUNTIME_STOPPED)
            self.qd = (self.q - q_prev) / self.dt
            self.rg2.step(self.dt)
            self.trace.append((self.timestamp, self.q.copy()))
            if self._pending_fault is not None and prog is not None and prog.moves:
                kind, after = self._pending_fault
                if self.timestamp - prog.started_at >= after:
                    self._pending_fault = None
                    self._fire(kind)
            if not self._stall_stream:
                for c in self._rtde_conns:
                    if c.running and c.output is not None and self.ticks % c.divider == 0:
                        values = {n: self._field(n) for n in c.output.names}
                        sends.append((c, rtde.pack_packet(rtde.DATA_PACKAGE,
                                                          c.output.encode(values))))
                if self.ticks % int(max(1, self.rate / 10)) == 0:
                    # the secondary interface streams primary-protocol state at 10 Hz
                    blob = struct.pack(">IB", 5 + 16, 16) + bytes(16)
                    sends.extend((c, blob) for c in self._script_conns)
        for c, data in sends:
            c.send(data)

    # -- RTDE server --------------------------------------------------------------------------

    def _accept_loop_rtde(self) -> None:
        self._accept_loop(self._rtde_server, self._serve_rtde, "rtde")

    def _accept_loop_script(self) -> None:
        self._accept_loop(self._script_server, self._serve_script, "script")

    def _accept_loop_dashboard(self) -> None:
        self._accept_loop(self._dashboard_server, self._serve_dashboard, "dashboard")

    def _accept_loop(self, server: socket.socket, serve: Callable, kind: str) -> None:
        while not self._stop.is_set():
            try:
                sock, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(0.1)
            conn = _Conn(sock, kind)
            with self._lock:  # by name: drop_connections() replaces the lists
                getattr(self, f"_{kind}_conns").append(conn)
            self._spawn(serve, conn, name=f"fake-ur-{kind}-conn")

    def _forget(self, conn: _Conn) -> None:
        """Close a client connection and drop it (and, for RTDE, the inputs it claimed)."""
        conn.close()
        with self._lock:
            conns = getattr(self, f"_{conn.kind}_conns")
            if conn in conns:
                conns.remove(conn)
            for name in [n for n, c in self._claimed_inputs.items() if c is conn]:
                del self._claimed_inputs[name]

    def _serve_rtde(self, conn: _Conn) -> None:
        reader = rtde.PacketReader()
        try:
            for data in conn.chunks(self._stop):
                try:
                    packets = reader.feed(data)
                except rtde.RTDEProtocolError as exc:
                    log.warning("fake controller: bad RTDE input, closing: %s", exc)
                    break
                for ptype, payload in packets:
                    if self._stall_stream:
                        continue
                    reply = self._handle_rtde(conn, ptype, payload)
                    if reply is not None:
                        conn.send(reply)
        finally:
            self._forget(conn)

    def _handle_rtde(self, conn: _Conn, ptype: int, payload: bytes) -> bytes | None:
        P = rtde.pack_packet
        if ptype == rtde.REQUEST_PROTOCOL_VERSION:
            ok = len(payload) == 2 and struct.unpack(">H", payload)[0] == rtde.PROTOCOL_VERSION
            return P(ptype, bytes([int(ok)]))
        if ptype == rtde.GET_URCONTROL_VERSION:
            return P(ptype, struct.pack(">IIII", *self.version))
        if ptype == rtde.CONTROL_PACKAGE_SETUP_OUTPUTS:
            if len(payload) < 8:  # no frequency: refused, no types
                return P(ptype, b"\x00")
            (frequency,) = struct.unpack_from(">d", payload)
            names = _field_names(payload[8:])
            types = [rtde.OUTPUT_FIELDS.get(n, "NOT_FOUND") for n in names]
            ok = bool(names) and "NOT_FOUND" not in types and 0 < frequency <= self.rate
            if ok:
                conn.output = rtde.Recipe(1, tuple(names), tuple(types))
                conn.divider = max(1, int(round(self.rate / frequency)))
                self.output_setups.append((frequency, tuple(names)))
            return P(ptype, bytes([1 if ok else 0]) + ",".join(types).encode("ascii"))
        if ptype == rtde.CONTROL_PACKAGE_SETUP_INPUTS:
            names = _field_names(payload)
            with self._lock:
                # One id per input setup request on this connection, in order, whether or not
                # the recipe is accepted (a refused recipe answers id 0 but uses its number), so
                # a client that counts its requests (ur_rtde does) never writes to a neighbour.
                conn.input_requests += 1
                recipe_id = conn.input_requests
                types = []
                for n in names:
                    holder = self._claimed_inputs.get(n)
                    if n not in rtde.INPUT_FIELDS:
                        types.append("NOT_FOUND")
                    elif holder is not None and holder is not conn and holder.alive:
                        types.append("IN_USE")
                    else:
                        types.append(rtde.INPUT_FIELDS[n])
                ok = bool(names) and recipe_id <= 255 and \
                    all(t in rtde.TYPE_FORMATS for t in types)
                if ok:
                    conn.inputs[recipe_id] = rtde.Recipe(recipe_id, tuple(names), tuple(types))
                    for n in names:
                        self._claimed_inputs[n] = conn
            return P(ptype, bytes([recipe_id if ok else 0]) + ",".join(types).encode("ascii"))
        if ptype == rtde.CONTROL_PACKAGE_START:
            conn.running = conn.output is not None
            return P(ptype, bytes([int(conn.running)]))
        if ptype == rtde.CONTROL_PACKAGE_PAUSE:
            conn.running = False
            return P(ptype, b"\x01")
        if ptype == rtde.DATA_PACKAGE:
            recipe = conn.inputs.get(payload[0]) if payload else None
            if recipe is None:
                self._script_error(f"RTDE data package for unknown input recipe {payload[:1]!r}")
                return None
            try:
                values = recipe.decode(payload)
            except rtde.RTDEProtocolError as exc:
                self._script_error(str(exc))
                return None
            with self._lock:
                self._apply_inputs(values)
            return None
        if ptype == rtde.TEXT_MESSAGE:
            try:
                self.messages.append(rtde.parse_text_message(payload)[0])
            except rtde.RTDEProtocolError as exc:
                self._script_error(str(exc))
            return None
        return None

    def _apply_inputs(self, values: dict[str, object]) -> None:
        """Apply one input data package: masked digital outputs (standard, configurable,
        tool), masked analog outputs, the speed slider; registers are kept for reading back."""
        self.input_values.update(values)
        for prefix, first, width in (("standard", 0, 8), ("configurable", 8, 8),
                                     ("tool", 16, 2)):
            mask = int(values.get(f"{prefix}_digital_output_mask", 0))
            level = int(values.get(f"{prefix}_digital_output", 0))
            for n in range(width):
                if mask >> n & 1:
                    self._set_digital(first + n, bool(level >> n & 1))
        mask = int(values.get("standard_analog_output_mask", 0))
        kind = int(values.get("standard_analog_output_type", 0))
        for n in range(2):
            if mask >> n & 1:
                ratio = float(np.clip(values.get(f"standard_analog_output_{n}", 0.0), 0.0, 1.0))
                self.analog_out_voltage[n] = bool(kind >> n & 1)
                # the ratio spans 0-10 V or 4-20 mA (UR control box analog outputs)
                self.analog_out[n] = 10.0 * ratio if self.analog_out_voltage[n] \
                    else 4.0 + 16.0 * ratio
        if int(values.get("speed_slider_mask", 0)) & 1:
            self.speed_scaling = float(np.clip(values.get("speed_slider_fraction", 1.0), 0, 1))

    # -- URScript server ------------------------------------------------------------------------

    def _serve_script(self, conn: _Conn) -> None:
        buffer = ""
        try:
            for data in conn.chunks(self._stop):
                buffer += data.decode("utf-8", "replace")
                buffer = self._consume_scripts(buffer)
        finally:
            self._forget(conn)

    def _consume_scripts(self, buffer: str) -> str:
        """Run every complete program in ``buffer``; return the incomplete rest."""
        while True:
            stripped = buffer.lstrip()
            if not stripped:
                return ""
            if stripped.startswith("def "):
                lines = stripped.split("\n")
                end = next((k for k, ln in enumerate(lines) if ln.rstrip() == "end"), None)
                if end is None or end == len(lines) - 1 and not stripped.endswith("\n"):
                    return stripped
                text = "\n".join(lines[:end + 1]) + "\n"
                buffer = "\n".join(lines[end + 1:])
            else:
                if "\n" not in stripped:
                    return stripped
                text, buffer = stripped.split("\n", 1)
                text += "\n"
            self._load_script(text)

    def _load_script(self, text: str) -> None:
        with self._lock:
            if self.safety_mode not in rtde.SAFE_SAFETY_MODES:
                self.scripts.append(text)
                self._script_error("program refused: robot is in a stop "
                                   f"(safety mode {self.safety_mode})")
                return
            if self.robot_mode != rtde.ROBOT_MODE_RUNNING:
                self.scripts.append(text)
                self._script_error("program refused: the robot is not running (robot mode "
                                   f"{rtde.ROBOT_MODE_NAMES.get(self.robot_mode)}): power on "
                                   "and release the brakes first")
                return
            self.scripts.append(text)
            try:
                programs = parse_program(text)
                for name, statements in programs:  # "compile": every function must exist
                    for stmt in statements:
                        if not hasattr(self, f"_do_{stmt.func.id}"):
                            raise ScriptError(f"program {name}: unknown function "
                                              f"{stmt.func.id}()")
            except ScriptError as exc:
                self._script_error(str(exc))
                return
            for name, statements in programs:
                prog = _Program(name, statements, started_at=self.timestamp)
                prog.moves = any(s.func.id in ("movej", "movel", "servoj") for s in statements)
                prog.runner = self._run(prog)
                self._program = prog
                self.programs_started += 1
                self.events.append((self.timestamp, "program", name))
                self.runtime_state = rtde.RUNTIME_PLAYING

    def _script_error(self, text: str) -> None:
        log.warning("fake controller: %s", text)
        self.errors.append(text)
        msg = rtde.pack_packet(rtde.TEXT_MESSAGE, rtde.pack_text_message(text[:255], "fake-ur", 2))
        for c in list(self._rtde_conns):
            c.send(msg)

    # -- the interpreter ------------------------------------------------------------------------

    def _eval(self, node: ast.AST) -> object:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, bool, str)):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = self._eval(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _ALLOWED_BINOPS:
            return _ALLOWED_BINOPS[type(node.op)](self._eval(node.left), self._eval(node.right))
        if isinstance(node, ast.List):
            return [self._eval(e) for e in node.elts]
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) \
                and node.value.id == "p":
            elts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            return _Pose(float(self._eval(e)) for e in elts)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            if node.func.id == "rg_get_width" and not node.args:
                return self.rg2.width * 1000.0
            if node.func.id == "get_actual_joint_positions" and not node.args:
                return list(self.q)
        raise ScriptError(f"unsupported expression {ast.unparse(node)!r}")

    def _run(self, prog: _Program) -> Iterator[None]:
        for stmt in prog.statements:
            name = stmt.func.id
            handler = getattr(self, f"_do_{name}", None)
            if handler is None:
                raise ScriptError(f"unknown function {name}()")
            args = [self._eval(a) for a in stmt.args]
            kwargs = {k.arg: self._eval(k.value) for k in stmt.keywords}
            try:
                gen = handler(*args, **kwargs)
            except TypeError as exc:
                raise ScriptError(f"{ast.unparse(stmt)}: {exc}") from None
            if gen is not None:
                yield from gen

    @staticmethod
    def _joints(value: object, what: str) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise ScriptError(f"{what} needs 6 finite values, got {value!r}")
        return arr

    def _pose_to_joints(self, value: object) -> np.ndarray:
        T = vector_to_pose(self._joints(value, "pose"))
        try:
            return ik.ik_nearest(T, self.q)
        except ValueError as exc:
            raise ScriptError(f"inverse kinematics failed for p{list(value)}: {exc}") from None

    def _do_movej(self, q, a=1.4, v=1.05, t=0.0, r=0.0) -> Iterator[None]:
        goal = self._pose_to_joints(q) if isinstance(q, _Pose) else self._joints(q, "movej")
        start = self.q.copy()
        delta = goal - start
        dist = float(np.max(np.abs(delta)))
        duration, s = _trapezoid(dist, v, a, float(t))
        self.target_q = goal.copy()
        tau = 0.0
        while tau < duration:
            tau = min(tau + self.dt, duration)
            self.q = start + delta * (s(tau) / dist)
            yield
        self.q = goal.copy()

    def _do_movel(self, pose, a=1.2, v=0.25, t=0.0, r=0.0) -> Iterator[None]:
        T0 = dh.fk(self.q)
        T1 = vector_to_pose(self._joints(pose, "movel")) if isinstance(pose, _Pose) \
            else dh.fk(self._joints(pose, "movel"))
        dp = T1[:3, 3] - T0[:3, 3]
        rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T0[:3, :3].T @ T1[:3, :3]))
        length = float(np.linalg.norm(dp))
        angle = float(np.linalg.norm(rvec))
        dist = length if length > 1e-6 else angle
        duration, s = _trapezoid(dist, v, a, float(t))
        tau = 0.0
        while tau < duration:
            tau = min(tau + self.dt, duration)
            u = s(tau) / dist
            T = np.eye(4)
            T[:3, 3] = T0[:3, 3] + u * dp
            R, _ = cv2.Rodrigues(np.ascontiguousarray(rvec * u))
            T[:3, :3] = T0[:3, :3] @ R
            try:
                self.q = ik.ik_nearest(T, self.q)
            except ValueError as exc:
                raise ScriptError(f"movel: inverse kinematics failed on the line: {exc}") from None
            self.target_q = self.q.copy()
            yield

    def _do_servoj(self, q, a=0.0, v=0.0, t=0.002, lookahead_time=0.1,
                   gain=300) -> Iterator[None]:
        goal = self._joints(q, "servoj")
        start = self.q.copy()
        self.target_q = goal.copy()
        n = max(1, int(round(float(t) / self.dt)))
        for k in range(1, n + 1):
            self.q = start + (goal - start) * (k / n)
            yield

    def _do_stopj(self, a=3.0) -> Iterator[None]:
        a = max(float(a), 1e-3)
        qd = self.qd.copy()
        while np.any(np.abs(qd) > 1e-9):
            dv = np.clip(-qd, -a * self.dt, a * self.dt)
            qd = qd + dv
            self.q = self.q + qd * self.dt
            yield
        self.target_q = self.q.copy()

    _do_stopl = _do_stopj

    def _do_zero_ftsensor(self) -> None:
        self._force_zero = self._raw_force()

    def _do_sleep(self, t) -> Iterator[None]:
        for _ in range(max(0, int(round(float(t) / self.dt)))):
            yield

    def _do_sync(self) -> Iterator[None]:
        yield

    def _do_textmsg(self, *args) -> None:
        self.messages.append(" ".join(str(a) for a in args))

    def _do_set_tcp(self, pose) -> None:
        self._joints(pose, "set_tcp")

    def _set_digital(self, bit: int, value: bool) -> None:
        old = bool(self.digital_out >> bit & 1)
        self.digital_out = self.digital_out | (1 << bit) if value else \
            self.digital_out & ~(1 << bit)
        if bit == 16 and value != old:  # tool output 0 drives the RG2 (high = close)
            self._rg2_command(0.0 if value else self.rg2.max_width)

    def _rg2_command(self, width: float) -> None:
        self.rg2.command(width)
        self.events.append((self.timestamp, "rg2", self.rg2.target))

    def _do_set_tool_digital_out(self, n, b) -> None:
        if int(n) not in (0, 1):
            raise ScriptError(f"set_tool_digital_out: tool output {n} does not exist (0 or 1)")
        self._set_digital(16 + int(n), bool(b))

    def _do_set_digital_out(self, n, b) -> None:
        if not 0 <= int(n) <= 9:
            raise ScriptError(f"set_digital_out: output {n} out of range 0..9")
        self._set_digital(int(n) if int(n) < 8 else 16 + int(n) - 8, bool(b))

    def _do_set_configurable_digital_out(self, n, b) -> None:
        if not 0 <= int(n) <= 7:
            raise ScriptError(f"set_configurable_digital_out: output {n} out of range 0..7")
        self._set_digital(8 + int(n), bool(b))

    def _do_set_standard_digital_out(self, n, b) -> None:
        if not 0 <= int(n) <= 7:
            raise ScriptError(f"set_standard_digital_out: output {n} out of range 0..7")
        self._set_digital(int(n), bool(b))

    def _do_write_output_float_register(self, n, value) -> None:
        if not 0 <= int(n) <= 47:
            raise ScriptError(f"write_output_float_register: register {n} out of range 0..47")
        self.float_registers[int(n)] = float(value)

    def _do_write_output_integer_register(self, n, value) -> None:
        if not 0 <= int(n) <= 47:
            raise ScriptError(f"write_output_integer_register: register {n} out of range 0..47")
        self.int_registers[int(n)] = int(value)

    def _do_write_output_boolean_register(self, n, value) -> None:
        if not 0 <= int(n) <= 127:
            raise ScriptError(f"write_output_boolean_register: register {n} out of range 0..127")
        bit = 1 << int(n)
        self.bool_registers = self.bool_registers | bit if value else self.bool_registers & ~bit

    def _do_rg_grip(self, width, force=40.0, tool_index=0, blocking=True, depth_comp=False,
                    popupmsg=True) -> Iterator[None]:
        if not 3.0 <= float(force) <= 40.0:
            raise ScriptError(f"rg_grip: force {force} N outside the RG2's 3-40 N")
        self._rg2_command(float(width) / 1000.0)
        if blocking:
            yield  # the gripper starts moving on the next cycle
            while self.rg2.moving:
                yield


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Fake UR5 controller on 127.0.0.1 (RTDE, "
                                     "URScript, dashboard) for trying pushgrasp's real adapter "
                                     "or other UR clients.")
    parser.add_argument("--rate", type=float, default=500.0, help="state rate, Hz")
    parser.add_argument("--object-width", type=float, default=None,
                        help="width (m) of an object the RG2 closes on")
    parser.add_argument("--standard-ports", action="store_true",
                        help="listen on UR's ports 30004 (RTDE), 30002 (URScript) and 29999 "
                        "(dashboard), as clients with fixed ports (ur_rtde) expect")
    parser.add_argument("--power-off", action="store_true",
                        help="start powered off (power on and release the brakes over the "
                        "dashboard, as after a controller boot)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    ports = STANDARD_PORTS if args.standard_ports else {}
    fake = FakeURController(rate=args.rate, rg2=FakeRG2(object_width=args.object_width),
                            powered=not args.power_off, **ports)
    with fake:
        print(f"fake UR controller: RTDE on 127.0.0.1:{fake.rtde_port}, URScript on "
              f"127.0.0.1:{fake.script_port}, dashboard on 127.0.0.1:{fake.dashboard_port}")
        print(f"use: robot=real robot.host=127.0.0.1 robot.rtde_port={fake.rtde_port} "
              f"robot.script_port={fake.script_port} robot.dashboard_port={fake.dashboard_port}",
              flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
