"""The URScript interpreter of the fake controller: expressions and the functions it runs.

Mixed into :class:`~pushgrasp.hal.fake.controller.FakeURController`. Each ``_do_<name>`` is the
URScript function ``name``; one returning a generator takes one controller tick per ``yield``.
Motion functions write the commanded joint sample (``q_cmd``) that the plant follows; they start
from the commanded position, so a plant's tracking error never accumulates into the path.
Understood: ``movej`` (joint or pose target, trapezoidal profile, ``t`` honoured), ``movel``
(straight line in base, the package's IK each tick), ``servoj`` (tracks the target over ``t``),
``stopj``/``stopl``, ``sleep``, ``sync``, ``set_tool_digital_out``, ``set_digital_out``,
``set_standard_digital_out``, ``set_configurable_digital_out``,
``write_output_{float,integer,boolean}_register``, ``set_tcp``, ``textmsg``, ``zero_ftsensor``,
OnRobot's ``rg_grip(width_mm, force_N, ...)``, and the expressions ``rg_get_width()`` and
``get_actual_joint_positions()``.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Iterator

import cv2
import numpy as np

from pushgrasp.hal.fake.script import (
    ALLOWED_BINOPS,
    Program,
    ScriptError,
    ScriptPose,
    call_name,
    trapezoid,
)
from pushgrasp.hal.fake.state import ControllerState
from pushgrasp.hal.real.urscript import vector_to_pose
from pushgrasp.kinematics import dh, ik

# the bit of tool digital output 0 in the controller's digital outputs (RTDE's
# actual_digital_output_bits: standard 0-7, configurable 8-15, tool 16-17); it drives the RG2
TOOL_OUTPUT_BIT = 16

class ScriptInterpreter(ControllerState):
    """URScript functions acting on the controller's state (a mixin; see module docstring)."""

    def _eval(self, node: ast.AST) -> object:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, bool, str)):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = self._number(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in ALLOWED_BINOPS:
            return ALLOWED_BINOPS[type(node.op)](self._eval(node.left), self._eval(node.right))
        if isinstance(node, ast.List):
            return [self._eval(e) for e in node.elts]
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) \
                and node.value.id == "p":
            elts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            return ScriptPose(float(self._number(e)) for e in elts)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            if node.func.id == "rg_get_width" and not node.args:
                return self.rg2.width * 1000.0
            if node.func.id == "get_actual_joint_positions" and not node.args:
                return list(self.q)
        raise ScriptError(f"unsupported expression {ast.unparse(node)!r}")

    def _number(self, node: ast.AST) -> int | float:
        """The value of ``node``, which must be a number (a pose entry, a negated operand)."""
        v = self._eval(node)
        if not isinstance(v, (int, float)):
            raise ScriptError(f"expected a number, got {ast.unparse(node)!r}")
        return v

    def _run(self, prog: Program) -> Iterator[None]:
        for stmt in prog.statements:
            name = call_name(stmt)
            handler = getattr(self, f"_do_{name}", None)
            if handler is None:
                raise ScriptError(f"unknown function {name}()")
            args = [self._eval(a) for a in stmt.args]
            kwargs = {_keyword_name(k): self._eval(k.value) for k in stmt.keywords}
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

    def _pose_to_joints(self, value: ScriptPose) -> np.ndarray:
        T = vector_to_pose(self._joints(value, "pose"))
        try:
            return ik.ik_nearest(T, self.q_cmd)
        except ValueError as exc:
            raise ScriptError(f"inverse kinematics failed for p{list(value)}: {exc}") from None

    def _do_movej(self, q, a=1.4, v=1.05, t=0.0, r=0.0) -> Iterator[None]:
        goal = self._pose_to_joints(q) if isinstance(q, ScriptPose) else self._joints(q, "movej")
        start = self.q_cmd.copy()
        delta = goal - start
        dist = float(np.max(np.abs(delta)))
        duration, s = trapezoid(dist, v, a, float(t))
        self.target_q = goal.copy()
        tau = 0.0
        while tau < duration:
            tau = min(tau + self.dt, duration)
            self.q_cmd = start + delta * (s(tau) / dist)
            yield
        self.q_cmd = goal.copy()

    def _do_movel(self, pose, a=1.2, v=0.25, t=0.0, r=0.0) -> Iterator[None]:
        T0 = dh.fk(self.q_cmd)
        T1 = vector_to_pose(self._joints(pose, "movel")) if isinstance(pose, ScriptPose) \
            else dh.fk(self._joints(pose, "movel"))
        dp = T1[:3, 3] - T0[:3, 3]
        rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T0[:3, :3].T @ T1[:3, :3]))
        length = float(np.linalg.norm(dp))
        angle = float(np.linalg.norm(rvec))
        dist = length if length > 1e-6 else angle
        duration, s = trapezoid(dist, v, a, float(t))
        tau = 0.0
        while tau < duration:
            tau = min(tau + self.dt, duration)
            u = s(tau) / dist
            T = np.eye(4)
            T[:3, 3] = T0[:3, 3] + u * dp
            R, _ = cv2.Rodrigues(np.ascontiguousarray(rvec * u))
            T[:3, :3] = T0[:3, :3] @ R
            try:
                self.q_cmd = ik.ik_nearest(T, self.q_cmd)
            except ValueError as exc:
                raise ScriptError(f"movel: inverse kinematics failed on the line: {exc}") from None
            self.target_q = self.q_cmd.copy()
            yield

    def _do_servoj(self, q, a=0.0, v=0.0, t=0.002, lookahead_time=0.1,
                   gain=300) -> Iterator[None]:
        goal = self._joints(q, "servoj")
        start = self.q_cmd.copy()
        self.target_q = goal.copy()
        n = max(1, int(round(float(t) / self.dt)))
        for k in range(1, n + 1):
            self.q_cmd = start + (goal - start) * (k / n)
            yield

    def _do_stopj(self, a=3.0) -> Iterator[None]:
        a = max(float(a), 1e-3)
        qd = self.qd_cmd.copy()
        while np.any(np.abs(qd) > 1e-9):
            dv = np.clip(-qd, -a * self.dt, a * self.dt)
            qd = qd + dv
            self.q_cmd = self.q_cmd + qd * self.dt
            yield
        self.target_q = self.q_cmd.copy()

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
        if bit == TOOL_OUTPUT_BIT and value != old:  # tool output 0 drives the RG2 (high closes)
            self._rg2_command(0.0 if value else self.rg2.max_width)

    def _rg2_command(self, width: float, force: float | None = None) -> None:
        self.rg2.command(width, force)
        self.events.append((self.timestamp, "rg2", self.rg2.target))

    def _do_set_tool_digital_out(self, n, b) -> None:
        if int(n) not in (0, 1):
            raise ScriptError(f"set_tool_digital_out: tool output {n} does not exist (0 or 1)")
        self._set_digital(TOOL_OUTPUT_BIT + int(n), bool(b))

    def _do_set_digital_out(self, n, b) -> None:
        if not 0 <= int(n) <= 9:
            raise ScriptError(f"set_digital_out: output {n} out of range 0..9")
        self._set_digital(int(n) if int(n) < 8 else TOOL_OUTPUT_BIT + int(n) - 8, bool(b))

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
        self._rg2_command(float(width) / 1000.0, float(force))
        if blocking:
            yield  # the gripper starts moving on the next cycle
            while self.rg2.moving:
                yield


def _keyword_name(keyword: ast.keyword) -> str:
    """The name of a ``name=value`` argument (URScript has no ``**mapping`` arguments)."""
    if keyword.arg is None:
        raise ScriptError(f"unsupported argument {ast.unparse(keyword)!r}")
    return keyword.arg
