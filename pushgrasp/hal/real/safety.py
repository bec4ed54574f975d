"""Checks made before any command leaves for the robot, and the protective-stop latch.

* Motion checks (:meth:`SafetyGuard.check_samples`): every joint sample inside the joint limits,
  every tool point (``safety.tool_points`` in the tool0 frame, by forward kinematics) inside the
  safe box, joint speeds and accelerations and tool-point speeds under the caps. A violation
  raises :class:`OutOfWorkspace` (or its subclass :class:`SpeedLimitExceeded`) naming the sample,
  the joint or axis and the limit; nothing is sent.
* State checks (:meth:`SafetyGuard.check_state`): a safety mode other than normal/reduced
  (protective stop, emergency stop, violation, fault, ...), a robot mode other than running, or
  a paused/pausing program raise :class:`ProtectiveStop` and *latch*: every later command is
  refused (again with ``ProtectiveStop``, before sending) until :meth:`SafetyGuard.clear` sees a
  healthy state after the user has cleared the stop on the robot.

A runtime state of "stopped" is the idle state between programs sent over the secondary
interface, so it is accepted before a motion; during a motion, the program stopping before the
target is reached is reported by the arm as a stop (see ``arm.UR5Arm``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import SupportsInt

import numpy as np

from pushgrasp.hal.interfaces import OutOfWorkspace, ProtectiveStop
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.config import SafetyConfig

log = logging.getLogger(__name__)


class SpeedLimitExceeded(OutOfWorkspace):
    """A trajectory is faster than the configured caps; nothing was sent."""


def state_int(state: rtde.State, name: str) -> int:
    """Integer output field ``name`` of ``state`` (a mode, a status word, an int register)."""
    value = state[name]
    if not isinstance(value, SupportsInt):
        raise TypeError(f"RTDE output field {name!r} is {value!r}, not an integer")
    return int(value)


def describe_state(state: rtde.State) -> str:
    """Human-readable robot / safety / runtime modes of a state."""
    parts = []
    if "robot_mode" in state.values:
        m = state_int(state, "robot_mode")
        parts.append(f"robot mode {m} ({rtde.ROBOT_MODE_NAMES.get(m, 'unknown')})")
    if "safety_mode" in state.values:
        m = state_int(state, "safety_mode")
        parts.append(f"safety mode {m} ({rtde.SAFETY_MODE_NAMES.get(m, 'unknown')})")
    if "runtime_state" in state.values:
        m = state_int(state, "runtime_state")
        parts.append(f"runtime state {m} ({rtde.RUNTIME_STATE_NAMES.get(m, 'unknown')})")
    return ", ".join(parts)


def stop_reason(state: rtde.State) -> str | None:
    """Why ``state`` forbids motion, or None if it allows it."""
    v = state.values
    if "safety_mode" in v and state_int(state, "safety_mode") not in rtde.SAFE_SAFETY_MODES:
        m = state_int(state, "safety_mode")
        return f"safety mode is {rtde.SAFETY_MODE_NAMES.get(m, m)}"
    if "robot_mode" in v and state_int(state, "robot_mode") != rtde.ROBOT_MODE_RUNNING:
        m = state_int(state, "robot_mode")
        return f"robot mode is {rtde.ROBOT_MODE_NAMES.get(m, m)}, not running"
    if "runtime_state" in v and state_int(state, "runtime_state") in (rtde.RUNTIME_PAUSING,
                                                                      rtde.RUNTIME_PAUSED):
        return f"program is {rtde.RUNTIME_STATE_NAMES[state_int(state, 'runtime_state')]}"
    return None


class SafetyGuard:
    """Limits checked before sending, plus the latched protective stop.

    ``fk``: forward kinematics ``q (6,) -> T_base_tool0 (4,4)``; ``joint_limits``: (6, 2) rad.
    """

    def __init__(self, cfg: SafetyConfig, joint_limits: np.ndarray,
                 fk: Callable[[np.ndarray], np.ndarray]) -> None:
        self.cfg = cfg
        self.joint_limits = np.asarray(joint_limits, dtype=np.float64).reshape(6, 2)
        self.fk = fk
        self.tool_points = np.asarray(cfg.tool_points, dtype=np.float64).reshape(-1, 3)
        self._latched: str | None = None
        #: ``time.monotonic()`` when the stop latched (recovery waits UR's 5 s from it).
        self.latched_at: float | None = None
        self._lock = threading.Lock()

    # -- the latch ------------------------------------------------------------------------

    @property
    def stopped(self) -> str | None:
        """The latched stop reason, or None."""
        return self._latched

    def latch(self, reason: str) -> ProtectiveStop:
        with self._lock:
            if self._latched is None:
                self._latched = reason
                self.latched_at = time.monotonic()
                log.error("protective stop latched: %s", reason)
        return ProtectiveStop(
            f"{reason}; no command is sent until the stop is cleared on the robot (pendant) "
            "and clear_protective_stop() is called"
        )

    def require_clear(self) -> None:
        """Raise :class:`ProtectiveStop` if a stop is latched."""
        if self._latched is not None:
            raise ProtectiveStop(
                f"refusing to send: a protective stop is latched ({self._latched}); clear it on "
                "the robot and call clear_protective_stop()"
            )

    def check_state(self, state: rtde.State) -> None:
        """Latch and raise if ``state`` shows a stop (see module docstring)."""
        reason = stop_reason(state)
        if reason is not None:
            raise self.latch(f"robot stopped: {reason} ({describe_state(state)})")

    def clear(self, state: rtde.State) -> None:
        """Release the latch if ``state`` is healthy, else raise :class:`ProtectiveStop`."""
        reason = stop_reason(state)
        if reason is not None:
            raise ProtectiveStop(f"cannot clear: the robot is still stopped ({reason}); clear it "
                                 "on the pendant first")
        with self._lock:
            self._latched = None
            self.latched_at = None

    # -- motion checks ----------------------------------------------------------------------

    def check_joints(self, q: np.ndarray, what: str = "target") -> None:
        q = np.asarray(q, dtype=np.float64).reshape(6)
        if not np.all(np.isfinite(q)):
            raise OutOfWorkspace(f"{what}: joint vector has non-finite values {q}")
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            j = int(bad[0])
            raise OutOfWorkspace(f"{what}: joint {j} = {q[j]:.4f} rad is outside its limits "
                                 f"[{lo[j]:.4f}, {hi[j]:.4f}]; nothing was sent")

    def tool_points_in_base(self, q: np.ndarray) -> np.ndarray:
        """(P, 3) base-frame positions of the configured tool points at joints ``q``."""
        T = self.fk(np.asarray(q, dtype=np.float64))
        return self.tool_points @ T[:3, :3].T + T[:3, 3]

    def check_points(self, points: np.ndarray, what: str = "target") -> None:
        b = self.cfg.safe_box
        lo = np.array([b.x_min, b.y_min, b.z_min])
        hi = np.array([b.x_max, b.y_max, b.z_max])
        for k, p in enumerate(np.asarray(points, dtype=np.float64).reshape(-1, 3)):
            bad = np.flatnonzero((p < lo) | (p > hi))
            if bad.size:
                a = int(bad[0])
                axis = "xyz"[a]
                raise OutOfWorkspace(
                    f"{what}: tool point {k} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m is outside "
                    f"the safe box ({axis} must be in [{lo[a]:.3f}, {hi[a]:.3f}]); nothing was "
                    "sent (robot.safety.safe_box)"
                )

    def check_pose(self, T: np.ndarray, what: str = "target") -> None:
        """A Cartesian tool0 target: every tool point inside the safe box."""
        T = np.asarray(T, dtype=np.float64)
        self.check_points(self.tool_points @ T[:3, :3].T + T[:3, 3], what)

    def check_samples(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None,
                      qdd: np.ndarray | None = None) -> None:
        """Check a sampled trajectory (``t`` (N,), ``q``/``qd``/``qdd`` (N, 6))."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        q = np.asarray(q, dtype=np.float64).reshape(-1, 6)
        if not np.all(np.isfinite(q)):
            raise OutOfWorkspace("trajectory has non-finite joint samples; nothing was sent")
        for i in range(len(q)):
            self.check_joints(q[i], f"trajectory sample {i} (t={t[i]:.3f} s)")
        points = np.stack([self.tool_points_in_base(qi) for qi in q])  # (N, P, 3)
        for i in range(len(q)):
            self.check_points(points[i], f"trajectory sample {i} (t={t[i]:.3f} s)")
        s = self.cfg
        if qd is None and len(q) > 1:
            qd = np.gradient(q, t, axis=0)
        if qd is not None:
            qd = np.asarray(qd, dtype=np.float64).reshape(-1, 6)
            i, j = np.unravel_index(int(np.argmax(np.abs(qd))), qd.shape)
            if abs(qd[i, j]) > s.max_joint_velocity:
                raise SpeedLimitExceeded(
                    f"trajectory sample {i} (t={t[i]:.3f} s): joint {j} speed {abs(qd[i, j]):.3f}"
                    f" rad/s exceeds robot.safety.max_joint_velocity={s.max_joint_velocity}; "
                    "nothing was sent")
        if qdd is not None:
            qdd = np.asarray(qdd, dtype=np.float64).reshape(-1, 6)
            i, j = np.unravel_index(int(np.argmax(np.abs(qdd))), qdd.shape)
            if abs(qdd[i, j]) > s.max_joint_acceleration:
                raise SpeedLimitExceeded(
                    f"trajectory sample {i} (t={t[i]:.3f} s): joint {j} acceleration "
                    f"{abs(qdd[i, j]):.3f} rad/s^2 exceeds robot.safety.max_joint_acceleration="
                    f"{s.max_joint_acceleration}; nothing was sent")
        if len(q) > 1:
            dt = np.diff(t)
            dt = np.where(dt > 0, dt, np.inf)
            speed = np.linalg.norm(np.diff(points, axis=0), axis=2) / dt[:, None]  # (N-1, P)
            i, k = np.unravel_index(int(np.argmax(speed)), speed.shape)
            if speed[i, k] > s.max_tcp_velocity:
                raise SpeedLimitExceeded(
                    f"trajectory near t={t[i]:.3f} s: tool point {k} moves at {speed[i, k]:.3f} "
                    f"m/s, over robot.safety.max_tcp_velocity={s.max_tcp_velocity}; nothing was "
                    "sent")
