"""RTDE (Real-Time Data Exchange) client for UR controllers, protocol version 2.

Wire format (Universal Robots RTDE guide): every packet is ``uint16 size`` (including the three
header bytes) + ``uint8 type`` + payload, all big-endian. Types used here:

====  ===========================  =====================================================
type  request (client -> robot)    reply (robot -> client)
====  ===========================  =====================================================
 V    uint16 protocol version      uint8 accepted
 v    (empty)                      uint32 major, minor, bugfix, build
 O    double frequency + names     uint8 recipe id + comma-separated types
 I    comma-separated names        uint8 recipe id + comma-separated types
 S    (empty)                      uint8 accepted
 P    (empty)                      uint8 accepted
 U    uint8 recipe id + fields     (output data package, same layout)
 M    uint8 len + message, uint8 len + source, uint8 warning level (both ways)
====  ===========================  =====================================================

Unknown output names come back as ``NOT_FOUND`` and input names already taken by another client
as ``IN_USE``; both are reported by field name (:class:`UnknownField`, :class:`FieldInUse`).

Design: one background thread owns the receiving side of the socket. Data packages update the
latest :class:`State` (with the controller timestamp and the local receive time); every other
packet is a reply and goes to a queue that the request methods wait on with a deadline. Every
socket operation has a timeout, so a silent controller raises :class:`HardwareTimeout` and never
hangs; any malformed byte stream (bad size, unknown type, payload that does not match its recipe,
undecodable text) becomes :class:`RTDEProtocolError` (a :class:`HardwareError`) raised from the
next call, never a bare ``struct.error``.
"""

from __future__ import annotations

import logging
import queue
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from pushgrasp.hal.interfaces import HardwareError, HardwareTimeout, NotConnected
from pushgrasp.hal.real.realtime import check_priority, make_realtime

# one recipe field's value: a scalar (DOUBLE, INT32, UINT8, BOOL, ...) or a VECTOR6D/3D/6INT32 array
FieldValue = bool | int | float | np.ndarray

log = logging.getLogger(__name__)

PROTOCOL_VERSION = 2
HEADER = struct.Struct(">HB")
MAX_PACKET_SIZE = 0xFFFF
#: Socket timeout (s): bounds every send and is the receiver's period for noticing a stop.
SOCKET_POLL = 0.1

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")
CONTROL_PACKAGE_SETUP_INPUTS = ord("I")
CONTROL_PACKAGE_START = ord("S")
CONTROL_PACKAGE_PAUSE = ord("P")

PACKET_TYPES = {
    REQUEST_PROTOCOL_VERSION: "V (request protocol version)",
    GET_URCONTROL_VERSION: "v (controller version)",
    TEXT_MESSAGE: "M (text message)",
    DATA_PACKAGE: "U (data package)",
    CONTROL_PACKAGE_SETUP_OUTPUTS: "O (setup outputs)",
    CONTROL_PACKAGE_SETUP_INPUTS: "I (setup inputs)",
    CONTROL_PACKAGE_START: "S (start)",
    CONTROL_PACKAGE_PAUSE: "P (pause)",
}

#: RTDE type name -> struct format (without the byte-order prefix).
TYPE_FORMATS: dict[str, str] = {
    "DOUBLE": "d",
    "UINT64": "Q",
    "UINT32": "I",
    "INT32": "i",
    "UINT8": "B",
    "BOOL": "?",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}
VECTOR_TYPES = {"VECTOR3D", "VECTOR6D", "VECTOR6INT32", "VECTOR6UINT32"}


def _registers(prefix: str, type_name: str, n: int = 48, first: int = 0) -> dict[str, str]:
    return {f"{prefix}_{i}": type_name for i in range(first, first + n)}


#: Output fields of the UR controller and their types: UR's RTDE guide list for e-Series 5.x
#: (as carried by UR's own client library, ``ur_client_library`` ``data_package.cpp``), which
#: includes every field of software 5.11 and a few added later. The fake controller serves all
#: of them; a real controller answers ``NOT_FOUND`` for names newer than its software.
OUTPUT_FIELDS: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_current_window": "VECTOR6D",
    "actual_current_as_torque": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32",
    "euromap67_output_bits": "UINT32",
    "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    **_registers("output_bit_register", "BOOL", 64, 64),
    **_registers("output_int_register", "INT32"),
    **_registers("output_double_register", "DOUBLE"),
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **_registers("input_bit_register", "BOOL", 64, 64),
    **_registers("input_int_register", "INT32"),
    **_registers("input_double_register", "DOUBLE"),
    "actual_robot_energy_consumed": "DOUBLE",
    "actual_robot_braking_energy_dissipated": "DOUBLE",
    "encoder0_raw": "INT32",
    "encoder1_raw": "INT32",
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "ft_raw_wrench": "VECTOR6D",
    "wrench_calc_from_currents": "VECTOR6D",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
    "time_scale_source": "INT32",
    "tcp_offset": "VECTOR6D",
}

#: Input fields a client may claim with an input recipe (RTDE guide, e-Series 5.x; the tool
#: digital outputs are served by every e-Series controller though the guide omits them).
INPUT_FIELDS: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "external_force_torque": "VECTOR6D",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **_registers("input_bit_register", "BOOL", 64, 64),
    **_registers("input_int_register", "INT32"),
    **_registers("input_double_register", "DOUBLE"),
}

#: What ``UR5Arm`` and ``RG2Gripper`` read (timestamp, joints, TCP pose, modes, speed
#: scaling, digital outputs, tool analog inputs).
DEFAULT_OUTPUTS: tuple[str, ...] = (
    "timestamp",
    "actual_q",
    "actual_qd",
    "target_q",
    "actual_TCP_pose",
    "actual_TCP_force",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
    "speed_scaling",
    "actual_digital_output_bits",
    "tool_analog_input0",
    "tool_analog_input1",
)

#: Robot, safety and runtime codes (RTDE guide / URScript manual).
ROBOT_MODE_POWER_OFF, ROBOT_MODE_POWER_ON, ROBOT_MODE_IDLE, ROBOT_MODE_RUNNING = 3, 4, 5, 7
#: ``robot_status_bits``: bit 0 power on, bit 1 program running, bit 2 teach button pressed,
#: bit 3 power button pressed.
ROBOT_STATUS_POWER_ON, ROBOT_STATUS_PROGRAM_RUNNING = 1, 2
ROBOT_MODE_NAMES = {
    -1: "no controller", 0: "disconnected", 1: "confirm safety", 2: "booting", 3: "power off",
    4: "power on", 5: "idle", 6: "backdrive", 7: "running", 8: "updating firmware",
}
SAFETY_MODE_NAMES = {
    1: "normal", 2: "reduced", 3: "protective stop", 4: "recovery", 5: "safeguard stop",
    6: "system emergency stop", 7: "robot emergency stop", 8: "violation", 9: "fault",
    10: "validate joint id", 11: "undefined safety mode", 12: "automatic mode safeguard stop",
    13: "three-position enabling stop",
}
SAFE_SAFETY_MODES = frozenset({1, 2})
RUNTIME_STOPPING, RUNTIME_STOPPED, RUNTIME_PLAYING = 0, 1, 2
RUNTIME_PAUSING, RUNTIME_PAUSED, RUNTIME_RESUMING = 3, 4, 5
RUNTIME_STATE_NAMES = {0: "stopping", 1: "stopped", 2: "playing", 3: "pausing", 4: "paused",
                       5: "resuming"}


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


class RTDEProtocolError(HardwareError):
    """The controller sent bytes that are not valid RTDE (or not what was asked for)."""


class ConnectionLost(HardwareError):
    """The TCP connection to the controller closed or failed; call ``connect()`` again."""


class UnknownField(HardwareError):
    """The controller does not know some requested field names (``NOT_FOUND``)."""

    def __init__(self, names: Sequence[str], kind: str = "output") -> None:
        self.names = list(names)
        super().__init__(
            f"the controller does not know the RTDE {kind} field(s) {', '.join(self.names)} "
            "(NOT_FOUND): check the spelling against the RTDE guide for this firmware version"
        )


class FieldInUse(HardwareError):
    """Input fields are already claimed by another RTDE client (``IN_USE``)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        super().__init__(
            f"the RTDE input field(s) {', '.join(self.names)} are IN_USE by another client "
            "(e.g. a URCap or another program): disconnect it or use other registers"
        )


# --------------------------------------------------------------------------------------------
# Packets
# --------------------------------------------------------------------------------------------


def pack_packet(packet_type: int, payload: bytes = b"") -> bytes:
    """Header + payload of one RTDE packet."""
    size = HEADER.size + len(payload)
    if size > MAX_PACKET_SIZE:
        raise RTDEProtocolError(f"RTDE packet of {size} bytes exceeds the 65535-byte limit")
    return HEADER.pack(size, packet_type) + payload


class PacketReader:
    """Splits a byte stream into ``(type, payload)`` packets; validates headers.

    ``known_types`` limits the accepted packet types (default: all RTDE types); anything else,
    and a declared size below the header size, raises :class:`RTDEProtocolError`.
    """

    def __init__(self, known_types: frozenset[int] | None = None) -> None:
        self._buffer = bytearray()
        self._known = frozenset(PACKET_TYPES) if known_types is None else known_types

    @property
    def pending(self) -> int:
        """Bytes received but not yet forming a whole packet."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buffer.extend(data)
        packets = []
        while len(self._buffer) >= HEADER.size:
            size, ptype = HEADER.unpack_from(self._buffer, 0)
            if size < HEADER.size:
                raise RTDEProtocolError(
                    f"RTDE header declares a packet of {size} bytes, less than its own 3-byte "
                    f"header (type byte 0x{ptype:02x}): the stream is corrupt"
                )
            if ptype not in self._known:
                raise RTDEProtocolError(
                    f"unknown RTDE packet type 0x{ptype:02x} ({chr(ptype)!r}) of {size} bytes: "
                    "the stream is corrupt or the peer is not an RTDE server"
                )
            if len(self._buffer) < size:
                break
            packets.append((ptype, bytes(self._buffer[HEADER.size:size])))
            del self._buffer[:size]
        return packets


def _field_struct(types: Sequence[str]) -> struct.Struct:
    try:
        return struct.Struct(">" + "".join(TYPE_FORMATS[t] for t in types))
    except KeyError as exc:
        raise RTDEProtocolError(
            f"unknown RTDE field type {exc.args[0]!r}; known: {', '.join(TYPE_FORMATS)}"
        ) from None


@dataclass(frozen=True)
class Recipe:
    """An output or input recipe: id, field names and their RTDE types."""

    id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    _struct: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.names) != len(self.types):
            raise RTDEProtocolError(
                f"recipe {self.id}: {len(self.names)} names but {len(self.types)} types"
            )
        object.__setattr__(self, "_struct", _field_struct(self.types))

    @property
    def size(self) -> int:
        """Payload bytes of one data package (recipe id byte included)."""
        return 1 + self._struct.size

    def decode(self, payload: bytes) -> dict[str, FieldValue]:
        """Field values of a ``U`` payload (recipe id byte first); vectors as numpy arrays."""
        if len(payload) != self.size:
            raise RTDEProtocolError(
                f"data package for recipe {self.id} has {len(payload)} bytes, the recipe "
                f"({', '.join(self.names)}) needs {self.size}"
            )
        if payload[0] != self.id:
            raise RTDEProtocolError(f"data package for recipe {payload[0]}, expected {self.id}")
        flat = self._struct.unpack_from(payload, 1)
        values: dict[str, FieldValue] = {}
        i = 0
        for name, type_name in zip(self.names, self.types, strict=True):
            if type_name in VECTOR_TYPES:
                n = int(TYPE_FORMATS[type_name][0])
                dtype = np.float64 if type_name.endswith("D") else np.int64
                values[name] = np.array(flat[i:i + n], dtype=dtype)
                i += n
            else:
                values[name] = flat[i]
                i += 1
        return values

    def encode(self, values: Mapping[str, FieldValue]) -> bytes:
        """``U`` payload for ``values`` (every recipe field required)."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ValueError(f"recipe {self.id} needs values for {', '.join(missing)}")
        flat: list[object] = []
        for name, type_name in zip(self.names, self.types, strict=True):
            v = values[name]
            if type_name in VECTOR_TYPES:
                n = int(TYPE_FORMATS[type_name][0])
                arr = list(np.asarray(v).reshape(-1))
                if len(arr) != n:
                    raise ValueError(f"field {name} ({type_name}) needs {n} values, got {len(arr)}")
                flat.extend(float(x) if type_name.endswith("D") else int(x) for x in arr)
            elif type_name == "DOUBLE":
                flat.append(float(v))
            elif type_name == "BOOL":
                flat.append(bool(v))
            else:
                flat.append(int(v))
        try:
            return bytes([self.id]) + self._struct.pack(*flat)
        except struct.error as exc:
            raise ValueError(f"recipe {self.id}: value out of range for its type: {exc}") from None


def parse_setup_reply(payload: bytes, names: Sequence[str], kind: str) -> Recipe:
    """Recipe from an ``O``/``I`` reply; ``NOT_FOUND``/``IN_USE`` raise, naming the fields."""
    if len(payload) < 1:
        raise RTDEProtocolError(f"empty {kind} setup reply (needs a recipe id byte)")
    recipe_id = payload[0]
    try:
        types = payload[1:].decode("ascii").split(",") if len(payload) > 1 else []
    except UnicodeDecodeError:
        raise RTDEProtocolError(
            f"{kind} setup reply types are not ASCII: {payload[1:40]!r}") from None
    if len(types) != len(names):
        raise RTDEProtocolError(
            f"{kind} setup reply lists {len(types)} types for {len(names)} requested fields"
        )
    not_found = [n for n, t in zip(names, types, strict=True) if t == "NOT_FOUND"]
    if not_found:
        raise UnknownField(not_found, kind)
    in_use = [n for n, t in zip(names, types, strict=True) if t == "IN_USE"]
    if in_use:
        raise FieldInUse(in_use)
    unknown = [t for t in types if t not in TYPE_FORMATS]
    if unknown:
        raise RTDEProtocolError(f"{kind} setup reply has unknown field type(s) {unknown}")
    if recipe_id == 0:
        raise RTDEProtocolError(f"controller refused the {kind} recipe ({', '.join(names)})")
    return Recipe(recipe_id, tuple(names), tuple(types))


def pack_text_message(message: str, source: str = "pushgrasp", level: int = 1) -> bytes:
    """Payload of an ``M`` packet (protocol 2): len + message, len + source, warning level."""
    m = message.encode("utf-8")[:255]
    s = source.encode("utf-8")[:255]
    return bytes([len(m)]) + m + bytes([len(s)]) + s + bytes([level & 0xFF])


def parse_text_message(payload: bytes) -> tuple[str, str, int]:
    """(message, source, warning level) of an ``M`` payload."""
    try:
        n = payload[0]
        message = payload[1:1 + n]
        k = payload[1 + n]
        source = payload[2 + n:2 + n + k]
        level = payload[2 + n + k]
    except IndexError:
        raise RTDEProtocolError(f"truncated RTDE text message ({len(payload)} bytes)") from None
    if len(payload) != 3 + n + k or len(message) != n or len(source) != k:
        raise RTDEProtocolError(f"RTDE text message has {len(payload)} bytes, expected {3 + n + k}")
    return message.decode("utf-8", "replace"), source.decode("utf-8", "replace"), level


def _expect_size(payload: bytes, size: int, what: str) -> None:
    if len(payload) != size:
        raise RTDEProtocolError(f"{what} reply has {len(payload)} bytes, expected {size}")


# --------------------------------------------------------------------------------------------
# Client
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class State:
    """One received output data package.

    ``values``: field name -> value (vectors as numpy arrays). ``timestamp``: the controller's
    ``timestamp`` field (s since controller start; NaN if not in the recipe). ``received_at``:
    local ``time.monotonic()`` at reception. ``seq``: count of packages received on this
    connection (1 for the first).
    """

    values: dict[str, FieldValue]
    timestamp: float
    received_at: float
    seq: int

    def __getitem__(self, name: str) -> FieldValue:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"field {name!r} is not in the output recipe "
                           f"({', '.join(self.values)})") from None

    @property
    def age(self) -> float:
        return time.monotonic() - self.received_at


def close_socket(sock: socket.socket | None) -> None:
    """Shut a socket down both ways and close it (wakes a thread blocked in recv); None is
    ignored."""
    if sock is None:
        return
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    sock.close()


class RTDEClient:
    """RTDE protocol-2 client with a background receiver keeping the latest :class:`State`.

    Typical use::

        with RTDEClient(host) as c:               # connect + protocol version 2
            c.setup_outputs(DEFAULT_OUTPUTS, 125)
            c.start()
            s = c.wait_for_state(timeout=0.5)

    ``timeout`` bounds every request/reply exchange and ``connect_timeout`` the TCP connect.
    ``rt_priority`` (1-99; 0: ordinary scheduling) runs the receiver under ``SCHED_FIFO`` where
    the OS allows it (:mod:`~pushgrasp.hal.real.realtime`, ``ur_rtde``'s ``rt_priority``), so a
    busy process (renders, image processing) does not delay the stamping of arriving packages.
    """

    def __init__(self, host: str, port: int = 30004, timeout: float = 1.0,
                 connect_timeout: float = 2.0, history: int = 0, rt_priority: int = 0) -> None:
        self.rt_priority = check_priority(rt_priority, "rt_priority")
        #: Whether the OS granted ``rt_priority`` to the running receiver.
        self.realtime = False
        self.host, self.port = host, int(port)
        self.timeout, self.connect_timeout = float(timeout), float(connect_timeout)
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._replies: queue.Queue[tuple[int, bytes]] = queue.Queue()
        self._error: HardwareError | None = None
        self._latest: State | None = None
        self._seq = 0
        self._output: Recipe | None = None
        self._inputs: dict[int, Recipe] = {}
        self.controller_version: tuple[int, int, int, int] | None = None
        self.messages: deque[tuple[str, str, int]] = deque(maxlen=50)
        #: Recent (timestamp, received_at) pairs, for rate/loss measurements (0 = off).
        self.history: deque[tuple[float, float]] = deque(maxlen=history or 1)
        self._keep_history = history > 0
        self.bytes_sent = 0

    # -- connection ----------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        return self._sock is not None and self._error is None

    def connect(self) -> None:
        """Open the TCP connection, start the receiver and negotiate protocol version 2.

        A no-op on a healthy connection; a broken one is closed and opened again."""
        if self._sock is not None:
            if self._error is None:
                return
            self.disconnect()
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        except TimeoutError:
            raise HardwareTimeout(
                f"RTDE: no answer from {self.host}:{self.port} within {self.connect_timeout} s "
                "(robot off, wrong robot.host, or a firewall)"
            ) from None
        except OSError as exc:
            raise ConnectionLost(
                f"RTDE: cannot connect to {self.host}:{self.port}: {exc.strerror or exc} "
                "(check robot.host / robot.rtde_port and that the controller is on)"
            ) from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(SOCKET_POLL)  # bounds sends; the receiver's poll period
        self._sock = sock
        self._error = None
        self._latest, self._seq, self._output, self._inputs = None, 0, None, {}
        self._replies = queue.Queue()
        self._stop.clear()
        self._thread = threading.Thread(target=self._receive_loop, args=(sock,),
                                        name="rtde-receiver", daemon=True)
        self._thread.start()
        try:
            if not self.request_protocol_version(PROTOCOL_VERSION):
                raise HardwareError(
                    f"controller at {self.host}:{self.port} refused RTDE protocol version "
                    f"{PROTOCOL_VERSION} (needs controller software 3.5+ / 5.x)"
                )
            self.controller_version = self.get_controller_version()
        except BaseException:
            self.disconnect()
            raise

    def disconnect(self) -> None:
        """Close the socket and join the receiver (bounded); safe to call twice."""
        self._stop.set()
        sock, self._sock = self._sock, None
        close_socket(sock)
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        with self._cond:
            self._cond.notify_all()

    def __enter__(self) -> RTDEClient:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()

    # -- receiving -----------------------------------------------------------------------

    def _receive_loop(self, sock: socket.socket) -> None:
        self.realtime = make_realtime(self.rt_priority)
        reader = PacketReader()
        try:
            while not self._stop.is_set():
                try:
                    data = sock.recv(65536)
                except TimeoutError:
                    continue
                except OSError as exc:
                    if self._stop.is_set():
                        return
                    raise ConnectionLost(f"RTDE connection to {self.host}:{self.port} failed: "
                                         f"{exc}") from None
                if not data:
                    if self._stop.is_set():
                        return
                    partial = f" in the middle of a packet ({reader.pending} bytes)" \
                        if reader.pending else ""
                    raise ConnectionLost(
                        f"RTDE: the controller at {self.host}:{self.port} closed the "
                        f"connection{partial}; reconnect with connect()"
                    )
                for ptype, payload in reader.feed(data):
                    self._dispatch(ptype, payload)
        except HardwareError as exc:
            self._fail(exc)
        except Exception as exc:  # any decoding surprise is a protocol error, never a crash
            self._fail(RTDEProtocolError(f"RTDE: malformed data from the controller: {exc!r}"))

    def _dispatch(self, ptype: int, payload: bytes) -> None:
        if ptype == DATA_PACKAGE:
            recipe = self._output
            if recipe is None:
                raise RTDEProtocolError("RTDE data package received before an output recipe "
                                        "was set up")
            values = recipe.decode(payload)
            now = time.monotonic()
            ts = float(values.get("timestamp", float("nan")))
            with self._cond:
                self._seq += 1
                self._latest = State(values, ts, now, self._seq)
                if self._keep_history:
                    self.history.append((ts, now))
                self._cond.notify_all()
        elif ptype == TEXT_MESSAGE:
            msg = parse_text_message(payload)
            self.messages.append(msg)
            log.info("controller message [%s, level %d]: %s", msg[1], msg[2], msg[0])
        else:
            self._replies.put((ptype, payload))

    def _fail(self, exc: HardwareError) -> None:
        log.warning("%s", exc)
        with self._cond:
            if self._error is None:
                self._error = exc
            self._cond.notify_all()

    def _check(self) -> None:
        if self._error is not None:
            raise self._error
        if self._sock is None:
            raise NotConnected(f"RTDE client for {self.host}:{self.port} is not connected; "
                               "call connect() first")

    # -- requests ------------------------------------------------------------------------

    def _send(self, ptype: int, payload: bytes = b"") -> None:
        self._check()
        data = pack_packet(ptype, payload)
        with self._send_lock:
            sock = self._sock
            if sock is None:
                raise NotConnected(f"RTDE client for {self.host}:{self.port} is not connected")
            try:
                sock.sendall(data)
            except TimeoutError:
                raise HardwareTimeout(f"RTDE: sending to {self.host}:{self.port} blocked for "
                                      f"more than {SOCKET_POLL} s") from None
            except OSError as exc:
                raise ConnectionLost(f"RTDE: send to {self.host}:{self.port} failed: {exc}") \
                    from None
        self.bytes_sent += len(data)

    def _request(self, ptype: int, payload: bytes = b"") -> bytes:
        while True:  # drop unsolicited replies, so a stale one never answers this request
            try:
                self._replies.get_nowait()
            except queue.Empty:
                break
        self._send(ptype, payload)
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._check()
                raise HardwareTimeout(
                    f"RTDE: no reply to {PACKET_TYPES[ptype]} from {self.host}:{self.port} "
                    f"within {self.timeout} s (controller silent)"
                )
            try:
                rtype, rpayload = self._replies.get(timeout=min(remaining, 0.05))
            except queue.Empty:
                self._check()
                continue
            if rtype == ptype:
                return rpayload
            raise RTDEProtocolError(
                f"RTDE: expected a reply to {PACKET_TYPES[ptype]}, got "
                f"{PACKET_TYPES.get(rtype, hex(rtype))}"
            )

    def request_protocol_version(self, version: int = PROTOCOL_VERSION) -> bool:
        reply = self._request(REQUEST_PROTOCOL_VERSION, struct.pack(">H", version))
        _expect_size(reply, 1, "protocol version")
        return bool(reply[0])

    def get_controller_version(self) -> tuple[int, int, int, int]:
        reply = self._request(GET_URCONTROL_VERSION)
        _expect_size(reply, 16, "controller version")
        return struct.unpack(">IIII", reply)

    def setup_outputs(self, names: Sequence[str], frequency: float = 125.0) -> Recipe:
        """Ask for ``names`` at ``frequency`` Hz; raises :class:`UnknownField` by name."""
        names = list(names)
        if not names:
            raise ValueError("setup_outputs needs at least one field name")
        if not frequency > 0:
            raise ValueError(f"RTDE output frequency must be > 0 Hz, got {frequency}")
        reply = self._request(CONTROL_PACKAGE_SETUP_OUTPUTS,
                              struct.pack(">d", frequency) + ",".join(names).encode("ascii"))
        recipe = parse_setup_reply(reply, names, "output")
        self._output = recipe
        return recipe

    def setup_inputs(self, names: Sequence[str]) -> Recipe:
        """Claim input fields; raises :class:`UnknownField` or :class:`FieldInUse` by name."""
        names = list(names)
        if not names:
            raise ValueError("setup_inputs needs at least one field name")
        reply = self._request(CONTROL_PACKAGE_SETUP_INPUTS, ",".join(names).encode("ascii"))
        recipe = parse_setup_reply(reply, names, "input")
        self._inputs[recipe.id] = recipe
        return recipe

    def start(self) -> None:
        """Start the output stream (needs an output recipe)."""
        if self._output is None:
            raise HardwareError("RTDE start() needs setup_outputs() first")
        reply = self._request(CONTROL_PACKAGE_START)
        _expect_size(reply, 1, "start")
        if not reply[0]:
            raise HardwareError(f"controller at {self.host} refused to start the RTDE stream")

    def pause(self) -> None:
        """Pause the output stream."""
        reply = self._request(CONTROL_PACKAGE_PAUSE)
        _expect_size(reply, 1, "pause")
        if not reply[0]:
            raise HardwareError(f"controller at {self.host} refused to pause the RTDE stream")

    def send(self, recipe: Recipe, values: Mapping[str, FieldValue]) -> None:
        """Send one input data package."""
        if recipe.id not in self._inputs:
            raise HardwareError(f"recipe {recipe.id} is not an input recipe of this connection")
        self._send(DATA_PACKAGE, recipe.encode(values))

    def send_message(self, message: str, source: str = "pushgrasp", level: int = 1) -> None:
        """Send a text message to the controller log."""
        self._send(TEXT_MESSAGE, pack_text_message(message, source, level))

    # -- state ---------------------------------------------------------------------------

    @property
    def packets_received(self) -> int:
        return self._seq

    def latest(self, max_age: float | None = None) -> State:
        """The newest state; :class:`HardwareTimeout` if none or older than ``max_age`` s."""
        self._check()
        state = self._latest
        if state is None:
            raise HardwareTimeout(f"RTDE: no state received yet from {self.host}:{self.port}")
        if max_age is not None and state.age > max_age:
            raise HardwareTimeout(
                f"RTDE: last state from {self.host}:{self.port} is {state.age:.3f} s old "
                f"(limit {max_age} s): the controller stopped streaming"
            )
        return state

    def wait_for_state(self, after_seq: int = 0, timeout: float | None = None) -> State:
        """Block until a state with ``seq > after_seq`` arrives; :class:`HardwareTimeout` if
        none within ``timeout`` s (default: the client timeout)."""
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                self._check()
                state = self._latest
                if state is not None and state.seq > after_seq:
                    return state
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise HardwareTimeout(
                        f"RTDE: no new state from {self.host}:{self.port} within {timeout} s "
                        "(controller silent or stream not started)"
                    )
                self._cond.wait(min(remaining, 0.05))
