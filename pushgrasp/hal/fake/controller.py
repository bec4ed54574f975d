"""A fake UR5 controller on loopback: RTDE, URScript text and a dashboard server over a plant.

For tests, for trying the real adapter without a robot, for other UR clients (SDU Robotics'
``ur_rtde`` connects unmodified to ``--standard-ports``), and, with the MuJoCo cell as its plant,
for the digital twin (``hal.twin``)::

    python -m pushgrasp.hal.real.fake_controller                   # OS-chosen ports, printed
    python -m pushgrasp.hal.real.fake_controller --standard-ports  # 30004, 30002, 29999

    with FakeURController() as fake:                   # or FakeURController(**STANDARD_PORTS)
        cfg = RealConfig(host="127.0.0.1", rtde_port=fake.rtde_port,
                         script_port=fake.script_port, dashboard_port=fake.dashboard_port)

The parts, one module each in this room: the RTDE server (:mod:`.rtde_server`), the URScript
server (:mod:`.script_server`), the parser (:mod:`.script`) and interpreter
(:mod:`.interpreter`), the dashboard server (:mod:`.dashboard_server`), loopback sockets
(:mod:`.connections`) and the plants (:mod:`.plant`). This module composes them and owns the
controller's clock, state and faults:

* **Clock.** One tick every ``1/rate`` controller seconds (500 Hz e-Series by default, 125 Hz
  CB3); the RTDE ``timestamp`` advances by exactly ``1/rate`` per tick, so a receiver can count
  lost packages. Controller time runs ``time_scale`` times faster than wall time (1: a robot's).
  Each tick runs one step of the program (the speed slider makes it one step every
  ``1/speed_scaling`` ticks), hands the commanded joint sample to the plant, and streams state
  divided down to each recipe's frequency. ``robot_status_bits`` says power on / program running.
* **Plant** (:class:`~pushgrasp.hal.fake.plant.Plant`): ``actual_q``, ``actual_qd``,
  ``actual_TCP_pose`` and the RG2 width are the plant's; ``actual_TCP_force`` is its contact force
  plus ``force_bias``, which ``zero_ftsensor()`` zeroes, as on a controller. Above
  ``force_limit`` (N; None: off) the controller raises a protective stop. The RG2 is driven by
  tool digital output 0 (high closes, low opens) or ``rg_grip``; its width is reported as a voltage
  on ``tool_analog_input0`` with the defaults of
  :class:`~pushgrasp.hal.real.config.GripperConfig`.
* **Faults**: :meth:`drop_connections`, :meth:`protective_stop`, :meth:`emergency_stop`
  (cleared with :meth:`clear_stop`, the pendant), :meth:`inject_garbage`, :meth:`stall`
  (silent stream and no replies, or an arm that stops moving), :meth:`refuse_programs`,
  :meth:`restart` (a reboot: powered off, same ports), and :meth:`fault_during_motion` to fire
  one of them a given time after the next motion program starts.
* **Real time** (``realtime_priority``, 0: off): the loop's thread runs under ``SCHED_FIFO``
  where the OS allows it (:mod:`pushgrasp.hal.real.realtime`), as a controller's loop does, so
  other work in the process or on the machine does not make its ticks late; behind its clock,
  it still rests a quarter period per tick.

It keeps every received program in ``scripts`` and a trace of measured joint positions (every
tick) in ``trace`` for tests. Kinematics: ``pushgrasp.kinematics.dh.fk`` and ``ik.ik_nearest``.
"""

from __future__ import annotations

import argparse
import logging
import math
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from pushgrasp.hal.fake.connections import ClientConnection, listen
from pushgrasp.hal.fake.dashboard_server import FakeDashboardServer
from pushgrasp.hal.fake.interpreter import ScriptInterpreter
from pushgrasp.hal.fake.plant import FakeRG2, KinematicPlant, Plant, PlantGripper
from pushgrasp.hal.fake.rtde_server import RTDEServer
from pushgrasp.hal.fake.script import Program
from pushgrasp.hal.fake.script_server import ScriptServer
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.realtime import check_priority, make_realtime

log = logging.getLogger(__name__)

#: A comfortable start pose (rad): elbow up, tool pointing down, above the workspace.
DEFAULT_Q0 = np.array([0.0, -1.9, 1.9, -1.571, -1.571, 0.0])

#: Reported by 'v': an e-Series software version, the controllers that stream RTDE at 500 Hz.
#: The fake serves every RTDE field UR's guide lists for it (``rtde.OUTPUT_FIELDS``).
CONTROLLER_VERSION = (5, 11, 1, 108318)

#: UR's standard ports, for ``FakeURController(**STANDARD_PORTS)``.
STANDARD_PORTS = {"rtde_port": 30004, "script_port": 30002, "dashboard_port": 29999}


class FakeURController(RTDEServer, ScriptServer, ScriptInterpreter, FakeDashboardServer):
    """Loopback fake UR5 controller over a :class:`~pushgrasp.hal.fake.plant.Plant` (see module
    docstring)."""

    def __init__(self, rate: float = 500.0, q0: np.ndarray | None = None,
                 rg2: FakeRG2 | None = None, trace_length: int = 200_000,
                 version: tuple[int, int, int, int] = CONTROLLER_VERSION,
                 rtde_port: int = 0, script_port: int = 0, dashboard_port: int = 0,
                 powered: bool = True, programs: dict[str, str] | None = None,
                 unlock_wait: float = 5.0, plant: Plant | None = None,
                 time_scale: float = 1.0, realtime_priority: int = 0) -> None:
        for name, port in (("rtde_port", rtde_port), ("script_port", script_port),
                           ("dashboard_port", dashboard_port)):
            if not 0 <= int(port) <= 65535:
                raise ValueError(f"{name}={port} is not a TCP port (0 = OS-chosen, 1..65535)")
        if not (math.isfinite(float(rate)) and float(rate) > 0):
            raise ValueError(f"rate={rate} Hz: the controller rate must be positive (e-Series "
                             "500, CB3 125)")
        if not (math.isfinite(float(time_scale)) and float(time_scale) > 0):
            raise ValueError(f"time_scale={time_scale}: controller seconds per wall second must "
                             "be positive (1: wall time)")
        #: SCHED_FIFO priority of the physics loop's thread (0: ordinary), and whether the OS
        #: granted it to the running loop (``hal.real.realtime``).
        self.realtime_priority = check_priority(realtime_priority, "realtime_priority")
        self.realtime = False
        self.rate = float(rate)
        #: Controller seconds per wall second: 1 is a robot's wall time; 4 runs the clock, the
        #: RTDE stream and every URScript timing four times faster, consistently.
        self.time_scale = float(time_scale)
        self.version = tuple(int(v) for v in version)
        self.dt = 1.0 / self.rate
        if plant is not None and rg2 is not None:
            raise ValueError("pass rg2 to the plant, not beside it")
        self.plant: Plant = plant if plant is not None else KinematicPlant(
            DEFAULT_Q0 if q0 is None else q0, rg2)
        if q0 is not None and plant is not None:
            self.plant.reset(np.asarray(q0, dtype=np.float64))
        #: The commanded joint sample the interpreter writes each tick and the plant follows.
        self.q_cmd = np.array(self.plant.q, dtype=np.float64)
        self.qd_cmd = np.zeros(6)
        self.target_q = self.q_cmd.copy()
        self.robot_mode = rtde.ROBOT_MODE_RUNNING if powered else rtde.ROBOT_MODE_POWER_OFF
        self.safety_mode = 1
        #: Controller time and ``time.monotonic()`` of the last protective stop. UR's 5 s unlock
        #: rule counts wall time times ``time_scale``, as a controller's clock runs: the stepped
        #: controller time falls behind on a starved machine.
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
        self.input_values: dict[str, rtde.FieldValue] = {}
        #: ``actual_TCP_force`` is the plant's contact force plus ``force_bias`` (N, the
        #: estimate's offset, removed by ``zero_ftsensor()``).
        self.force_bias = np.zeros(3)
        #: Above this contact force (N) the controller raises a protective stop, as a UR does
        #: past its force limit; None: never.
        self.force_limit: float | None = None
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
        #: Set to a deque to log ``(timestamp, time.monotonic())`` as each tick's RTDE data
        #: packages leave (for measurements: a late package late already when sent).
        self.sent_log: deque[tuple[float, float]] | None = None
        self._program: Program | None = None
        self._phase = 0.0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._rtde_conns: list[ClientConnection] = []
        self._script_conns: list[ClientConnection] = []
        self._dashboard_conns: list[ClientConnection] = []
        self._claimed_inputs: dict[str, ClientConnection] = {}
        self._qd_prev = np.zeros(6)
        self._refusals: list[str] = []  # reasons to refuse the next programs (fault injection)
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
                servers.append(listen(port))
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

    @property
    def lock(self) -> threading.RLock:
        """Held through every tick: hold it to read or change the plant between ticks."""
        return self._lock

    def plant_changed(self) -> None:
        """The plant was changed from outside (a scene rebuilt): drop any program and hold the
        arm where it now is."""
        with self._lock:
            running = self._program is not None
            self._halt(rtde.RUNTIME_STOPPED if running else self.runtime_state)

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

    def refuse_programs(self, n: int = 1, reason: str = "refused by fault injection") -> None:
        """Refuse the next ``n`` programs with a script error (``program refused: reason``)."""
        with self._lock:
            self._refusals = [str(reason)] * int(n)

    def restart(self, powered: bool = False) -> None:
        """A controller reboot: every connection closes, the program is gone, the clock starts
        again from 0 and the arm comes up powered off with its brakes on (``powered``: running)
        on the same ports; the plant stays where it is."""
        log.info("fake controller: restarting")
        ports = (self.rtde_port, self.script_port, self.dashboard_port)
        self.close()
        with self._lock:
            self._halt(rtde.RUNTIME_STOPPED)
            self._pending_fault, self._refusals = None, []
            self._stall_stream = self._stall_motion = False
            self.robot_mode = rtde.ROBOT_MODE_RUNNING if powered else rtde.ROBOT_MODE_POWER_OFF
            self.safety_mode = 1
            self.ticks, self.timestamp = 0, 0.0
            self.digital_out = 0
            self.speed_scaling = 1.0
            self.events.append((0.0, "fault", "restart"))
        self._requested_ports = ports
        self.start()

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

    def _check_force_limit(self) -> None:
        """A contact force over ``force_limit`` is a protective stop, as on a UR."""
        if self.force_limit is None or self.safety_mode != 1:
            return
        force = float(np.linalg.norm(self.plant.tcp_force()))
        if force > self.force_limit:
            log.info("fake controller: contact force %.1f N over the %.1f N limit: protective "
                     "stop", force, self.force_limit)
            self.events.append((self.timestamp, "fault", "force_limit"))
            self.protective_stop()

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
        """Drop the program and hold the arm where it is."""
        self._program = None
        self.q_cmd = np.array(self.plant.q, dtype=np.float64)
        self.qd_cmd = np.zeros(6)
        self._qd_prev = np.zeros(6)
        self.target_q = self.q_cmd.copy()
        self.runtime_state = runtime_state

    # -- state ----------------------------------------------------------------------------

    def trace_since(self, t0: float = -1.0) -> list[tuple[float, np.ndarray]]:
        """A copy of the joint trace ``(controller time, q)`` after ``t0`` (thread-safe)."""
        with self._lock:
            return [(t, q) for t, q in self.trace if t > t0]

    @property
    def q(self) -> np.ndarray:
        """Measured joint positions (the plant's), rad."""
        return self.plant.q

    @property
    def qd(self) -> np.ndarray:
        """Measured joint velocities (the plant's), rad/s."""
        return self.plant.qd

    @property
    def rg2(self) -> PlantGripper:
        return self.plant.rg2

    @property
    def contact_surface_z(self) -> float | None:
        """The kinematic plant's contact surface (see :class:`KinematicPlant`)."""
        return getattr(self.plant, "contact_surface_z", None)

    @contact_surface_z.setter
    def contact_surface_z(self, z: float | None) -> None:
        if not isinstance(self.plant, KinematicPlant):
            raise TypeError(f"contact_surface_z: a {type(self.plant).__name__} plant has no "
                            "contact surface to set (only the KinematicPlant models one)")
        self.plant.contact_surface_z = z

    @property
    def tcp_pose(self) -> np.ndarray:
        """Measured pose of tool0 in base (4x4)."""
        return self.plant.tcp_pose()

    def _raw_force(self) -> np.ndarray:
        """Force (N, base) on the tool: the plant's contact force plus ``force_bias``."""
        return np.asarray(self.plant.tcp_force(), dtype=np.float64) + self.force_bias

    # -- physics ----------------------------------------------------------------------------

    def _physics_loop(self) -> None:
        self.realtime = make_realtime(self.realtime_priority)
        next_t = time.monotonic()
        wall_dt = self.dt / self.time_scale
        while not self._stop.is_set():
            self._tick()
            next_t += wall_dt
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                if delay < -0.02:  # overloaded machine: catch up at most 10 ticks, then resync
                    next_t = time.monotonic()
                if self.realtime:  # a real-time loop behind its clock still leaves the CPU
                    self._stop.wait(wall_dt / 4)

    def _tick(self) -> None:
        sends: list[tuple[ClientConnection, bytes]] = []
        with self._lock:
            self.ticks += 1
            self.timestamp = self.ticks * self.dt
            q_prev = self.q_cmd.copy()
            prog = self._program
            # the speed slider scales program time: a program step every 1/speed_scaling ticks
            self._phase = min(self._phase + self.speed_scaling, 1.0) if prog is not None else 0.0
            if prog is not None and not self._stall_motion and self._phase >= 1.0 - 1e-9:
                self._phase -= 1.0
                runner = prog.runner
                if runner is None:  # every loaded program gets its runner as it is loaded
                    raise RuntimeError(f"fake UR controller: program {prog.name} has no runner")
                try:
                    next(runner)
                except StopIteration:
                    if self._program is prog:
                        self._program = None
                        self.runtime_state = rtde.RUNTIME_STOPPED
                except Exception as exc:  # a script error stops the program, never the fake
                    self._script_error(f"program {prog.name}: {exc}")
                    if self._program is prog:
                        self._halt(rtde.RUNTIME_STOPPED)
            self.qd_cmd = (self.q_cmd - q_prev) / self.dt
            qdd_cmd = (self.qd_cmd - self._qd_prev) / self.dt
            self._qd_prev = self.qd_cmd.copy()
            try:
                self.plant.step(self.dt, self.q_cmd, self.qd_cmd, qdd_cmd)
            except Exception as exc:  # a failing plant faults the robot, never the controller
                if self.safety_mode != 9:
                    log.error("fake controller: the plant failed (%s): robot fault", exc)
                    self.events.append((self.timestamp, "fault", f"plant: {exc}"))
                    self.safety_mode = 9  # SAFETY_MODE_FAULT
                    self._halt(rtde.RUNTIME_STOPPED)
            self.trace.append((self.timestamp, np.array(self.plant.q, dtype=np.float64)))
            self._check_force_limit()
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
        if sends and self.sent_log is not None:
            self.sent_log.append((self.timestamp, time.monotonic()))

    # -- RTDE server --------------------------------------------------------------------------

    def _accept_loop_rtde(self) -> None:
        self._accept_loop(self._rtde_server, self._serve_rtde, "rtde")

    def _accept_loop_script(self) -> None:
        self._accept_loop(self._script_server, self._serve_script, "script")

    def _accept_loop_dashboard(self) -> None:
        self._accept_loop(self._dashboard_server, self._serve_dashboard, "dashboard")

    def _accept_loop(self, server: socket.socket | None, serve: Callable, kind: str) -> None:
        if server is None:
            raise RuntimeError(f"fake UR controller: no {kind} server socket; call start() first")
        while not self._stop.is_set():
            try:
                sock, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(0.1)
            conn = ClientConnection(sock, kind)
            with self._lock:  # by name: drop_connections() replaces the lists
                getattr(self, f"_{kind}_conns").append(conn)
            self._spawn(serve, conn, name=f"fake-ur-{kind}-conn")

    def _forget(self, conn: ClientConnection) -> None:
        """Close a client connection and drop it (and, for RTDE, the inputs it claimed)."""
        conn.close()
        with self._lock:
            conns = getattr(self, f"_{conn.kind}_conns")
            if conn in conns:
                conns.remove(conn)
            for name in [n for n, c in self._claimed_inputs.items() if c is conn]:
                del self._claimed_inputs[name]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Fake UR5 controller on 127.0.0.1 (RTDE, "
                                     "URScript, dashboard) for trying pushgrasp's real adapter "
                                     "or other UR clients.")
    parser.add_argument("--rate", type=float, default=500.0,
                        help="controller rate, Hz (e-Series 500, CB3 125)")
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
                            powered=not args.power_off, rtde_port=ports.get("rtde_port", 0),
                            script_port=ports.get("script_port", 0),
                            dashboard_port=ports.get("dashboard_port", 0))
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

