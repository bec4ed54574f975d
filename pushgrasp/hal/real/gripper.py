"""``RG2Gripper``: the OnRobot RG2 on the UR tool flange, as a
:class:`~pushgrasp.hal.interfaces.Gripper`.

Two ways to drive it (``robot.gripper.mode``):

* ``tool_io`` (as VPG did): tool digital output ``tool_output`` high closes, low opens (force
  and width are preset on the gripper); the width is the voltage on ``width_field``
  (``tool_analog_input0``) mapped linearly between ``volts_closed`` (0 m) and ``volts_open``
  (``max_width``). ``open(width)`` can only open fully; a requested width is logged and ignored.
* ``urcap``: the OnRobot URCap function ``rg_grip(width_mm, force_N)`` (blocking), followed in
  the same program by ``write_output_float_register(urcap_width_register, rg_get_width())``, so
  the width (mm) comes back over RTDE in ``output_double_register_<n>``. The width is refreshed
  by each command (and once at connect).

A command is finished when its program has run to its end and, in ``tool_io`` mode, the width
is within 1 mm of the goal or has stayed within ``settle_tolerance`` for ``settle_time`` after
moving (fingers stopped on an object) or 0.5 s after the program ended without moving (already
there); in ``urcap`` mode the blocking ``rg_grip`` returning is the end. Otherwise
:class:`HardwareTimeout` after ``timeout``. Grasp detection (eq. 42 reward): the width after
closing is above ``closed_width``.

Shares the arm's :class:`~pushgrasp.hal.real.connection.URConnection` (pass
``connection=arm.connection``) so both obey one safety latch.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from pushgrasp.hal.interfaces import Gripper, HardwareTimeout
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.real.connection import SharedConnectionDevice, URConnection

log = logging.getLogger(__name__)

REACHED_TOLERANCE = 0.001  # m
RESPONSE_TIME = 0.5  # s the fingers may take to start moving


class RG2Gripper(SharedConnectionDevice, Gripper):
    """OnRobot RG2 through the UR controller (``tool_io`` or ``urcap`` mode)."""

    def __init__(self, cfg: RealConfig | None = None, connection: URConnection | None = None):
        self.cfg = cfg or RealConfig()
        self.gcfg = self.cfg.gripper
        self.max_width = float(self.gcfg.max_width)
        self.connection = connection or URConnection(self.cfg)
        self._holding = False

    # -- Device -------------------------------------------------------------------------------

    # connect, disconnect, is_connected: SharedConnectionDevice

    def _on_connect(self) -> None:
        if self.gcfg.mode == "urcap" and not self.cfg.dry_run \
                and self.connection.guard.stopped is None:
            self._command([], None)  # read the width once

    # -- reading ------------------------------------------------------------------------------

    def width_from_state(self, values: dict) -> float:
        g = self.gcfg
        if g.mode == "tool_io":
            volts = float(values[g.width_field])
            w = (volts - g.volts_closed) / (g.volts_open - g.volts_closed) * g.max_width
        else:
            w = float(values[f"output_double_register_{int(g.urcap_width_register)}"]) / 1000.0
        return float(np.clip(w, 0.0, g.max_width))

    def width(self) -> float:
        self._require()
        return self.width_from_state(self.connection.state().values)

    def grasp_detected(self) -> bool:
        return self.width() > self.gcfg.closed_width

    # -- commands -----------------------------------------------------------------------------

    def open(self, width: float | None = None) -> None:
        self._require()
        g = self.gcfg
        goal = g.max_width if width is None else float(np.clip(width, 0.0, g.max_width))
        if g.mode == "tool_io":
            if goal < g.max_width - REACHED_TOLERANCE:
                log.info("RG2 in tool_io mode opens fully; requested width %.3f m ignored", goal)
            goal = g.max_width
            lines = [us.set_tool_digital_out(g.tool_output, not g.close_level)]
        else:
            lines = [us.rg_grip(goal, g.force)]
        self._command(lines, goal)

    def close(self, force: float | None = None) -> float:
        self._require()
        g = self.gcfg
        f = float(np.clip(g.force if force is None else force, self.min_force, self.max_force))
        if g.mode == "tool_io":
            lines = [us.set_tool_digital_out(g.tool_output, g.close_level)]
        else:
            lines = [us.rg_grip(0.0, f)]
        return self._command(lines, 0.0)

    def _command(self, lines: list[str], goal: float | None) -> float:
        g = self.gcfg
        conn = self.connection
        if g.mode == "urcap":
            lines = lines + [us.write_output_float_register(g.urcap_width_register,
                                                            g.urcap_width_expression)]
        sent_at, token = conn.send_program(lines, "pushgrasp_gripper")
        if self.cfg.dry_run:
            return self.width_from_state(sent_at.values)
        w0 = self.width_from_state(sent_at.values)
        history: list[tuple[float, float]] = []
        finished_at: list[float] = []

        def done(st, finished: bool) -> bool:
            if not finished:
                return False
            w = self.width_from_state(st.values)
            if g.mode == "urcap" or goal is None:  # rg_grip blocks: its program end is the end
                return True
            now = time.monotonic()
            if not finished_at:
                finished_at.append(now)
            history.append((now, w))
            if abs(w - goal) <= REACHED_TOLERANCE:
                return True
            recent = [x for tx, x in history if tx >= now - g.settle_time]
            stable = (history[0][0] <= now - g.settle_time
                      and max(recent) - min(recent) <= g.settle_tolerance)
            moved = max(abs(x - w0) for _, x in history) > 0.001
            return stable and (moved or now - finished_at[0] >= RESPONSE_TIME)

        try:
            st = conn.wait_until(done, "gripper command", token, sent_at.seq, g.timeout)
        except HardwareTimeout as exc:
            raise HardwareTimeout(f"RG2 ({g.mode} mode): {exc}") from None
        return self.width_from_state(st.values)
