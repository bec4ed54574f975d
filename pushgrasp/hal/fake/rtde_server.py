"""The fake controller's RTDE server (port 30004 on a controller): protocol 2, as an e-Series.

Mixed into :class:`~pushgrasp.hal.fake.controller.FakeURController`. Requests V, v, O, I, S, P, U
(both ways) and M. It serves every output and input field of UR's RTDE guide
(``rtde.OUTPUT_FIELDS``/``INPUT_FIELDS``; fields the fake does not model read as zero) and answers
``NOT_FOUND`` for other names, ``IN_USE`` for inputs another connection holds. Name lists may end
with a comma (``a,b,``), as a controller accepts. *Input recipe ids*: every input setup request on
a connection takes the next id (1, 2, 3, ...), whether it is accepted or refused (a refused one
answers id 0), so a client that numbers its requests, as ``ur_rtde`` does, always writes the
recipe it meant. A data package for an unknown recipe or of the wrong size is refused with an
RTDE text message; a corrupt byte stream closes that connection. Inputs applied: standard,
configurable and tool digital outputs (masked), standard analog outputs (ratio to 0-10 V or
4-20 mA), the speed slider; registers are kept and read back.
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Mapping

import numpy as np

from pushgrasp.hal.fake.connections import ClientConnection
from pushgrasp.hal.fake.state import ControllerState
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.urscript import pose_to_vector
from pushgrasp.kinematics import dh

log = logging.getLogger(__name__)


def field_names(payload: bytes) -> list[str]:
    """Field names of an ``O``/``I`` request: comma-separated ASCII, a trailing comma allowed
    (as a controller does; ur_rtde ends every list with one). Empty or non-ASCII names stay in
    the list, so they come back ``NOT_FOUND`` at their position."""
    text = payload.decode("ascii", "replace")
    names = text.split(",")
    if len(names) > 1 and names[-1] == "":
        names.pop()
    return [] if names == [""] else names


class RTDEServer(ControllerState):
    """RTDE requests and the state fields of the controller (a mixin; see module docstring)."""

    def _serve_rtde(self, conn: ClientConnection) -> None:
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

    def _handle_rtde(self, conn: ClientConnection, ptype: int, payload: bytes) -> bytes | None:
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
            names = field_names(payload[8:])
            types = [rtde.OUTPUT_FIELDS.get(n, "NOT_FOUND") for n in names]
            ok = bool(names) and "NOT_FOUND" not in types and 0 < frequency <= self.rate
            if ok:
                conn.output = rtde.Recipe(1, tuple(names), tuple(types))
                conn.divider = max(1, int(round(self.rate / frequency)))
                self.output_setups.append((frequency, tuple(names)))
            return P(ptype, bytes([1 if ok else 0]) + ",".join(types).encode("ascii"))
        if ptype == rtde.CONTROL_PACKAGE_SETUP_INPUTS:
            names = field_names(payload)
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

    def _apply_inputs(self, values: Mapping[str, rtde.FieldValue]) -> None:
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

    def _field(self, name: str) -> rtde.FieldValue:
        """The value of output field ``name`` now (fields the fake does not model: zero)."""
        if name == "timestamp":
            return self.timestamp
        if name in ("actual_q", "target_q"):
            return self.q if name == "actual_q" else self.target_q
        if name in ("actual_qd", "target_qd"):
            return self.qd if name == "actual_qd" else self.qd_cmd
        if name == "actual_TCP_pose":
            return pose_to_vector(self.plant.tcp_pose())
        if name == "target_TCP_pose":
            return pose_to_vector(dh.fk(self.q_cmd))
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
