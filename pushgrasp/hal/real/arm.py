"""``UR5Arm``: the :class:`~pushgrasp.hal.interfaces.Arm` of a real UR5 over RTDE + URScript.

How a joint trajectory is sent (``execute``), chosen here:

* ``execute_mode: servoj`` (default): the trajectory is sampled every ``1/servo_rate`` s
  (125 Hz, the CB3 control rate) and sent as one generated URScript program of consecutive
  ``servoj(q_i, 0, 0, dt, lookahead, gain)`` lines, so the controller tracks the exact timing
  (quintic or Ruckig) planned by ``kinematics.trajectory``. One program, one TCP write: no
  streaming loop on the PC side whose jitter could reach the robot.
* ``execute_mode: movej``: waypoints every ``movej_waypoint_dt`` s sent as timed ``movej(q, t=..,
  r=blend)`` lines; fewer lines, the path is followed approximately (blends cut corners).

Before sending, every sample is checked by :class:`~pushgrasp.hal.real.safety.SafetyGuard`
(joint limits, safe box for the tool points, speed caps) and the arm must stand within
``safety.start_tolerance`` of the first sample. Completion is confirmed from the RTDE stream:
every joint within ``joint_tolerance`` of the last sample and every speed under
``still_velocity``, after the program has finished (or the nominal duration has passed);
otherwise ``stopj`` is sent and :class:`HardwareTimeout` raised after ``duration +
start_timeout + settle_timeout``. ``tcp_pose`` is computed from the measured joints with the
package's D-H model, so it is the flange ``tool0`` whatever TCP is set on the pendant.

``dry_run``: RTDE still connects (state is read, checks run), but programs are logged instead
of sent and nothing is waited for; the start-gap check is skipped since the arm stays put.
Program size: one ``servoj`` line per ``1/servo_rate`` s (sizes in docs/PERFORMANCE_NOTES.md);
the controller compiles a program before running it, which ``start_timeout`` allows for. For
long motions ``execute_mode: movej`` sends far fewer lines.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from pushgrasp.hal.interfaces import (
    Arm,
    ContactStop,
    HardwareError,
    HardwareTimeout,
    JointTrajectory,
    ProtectiveStop,
)
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.real.connection import SharedConnectionDevice, URConnection
from pushgrasp.hal.real.dashboard import SAFETY_STATUSES
from pushgrasp.hal.real.safety import SpeedLimitExceeded, stop_reason
from pushgrasp.kinematics import dh

log = logging.getLogger(__name__)

#: Seconds between unlock attempts while the controller still refuses (UR's 5 s rule).
UNLOCK_RETRY = 0.25


def ask_operator(question: str) -> bool:
    """Ask on the terminal; only ``y``/``yes`` agrees (no terminal: declined)."""
    try:
        return input(question).strip().lower() in ("y", "yes")
    except EOFError:
        return False


class UR5Arm(SharedConnectionDevice, Arm):
    """UR5 over RTDE (state) and the secondary interface (URScript)."""

    def __init__(self, cfg: RealConfig | None = None, connection: URConnection | None = None):
        self.cfg = cfg or RealConfig()
        self.connection = connection or URConnection(self.cfg)
        self._holding = False

    # -- Device -------------------------------------------------------------------------------

    # connect, disconnect, is_connected: SharedConnectionDevice

    # -- state --------------------------------------------------------------------------------

    def joint_positions(self) -> np.ndarray:
        self._require()
        return np.array(self.connection.state()["actual_q"], dtype=np.float64)

    def joint_velocities(self) -> np.ndarray:
        self._require()
        return np.array(self.connection.state()["actual_qd"], dtype=np.float64)

    def tcp_pose(self) -> np.ndarray:
        return dh.fk(self.joint_positions())

    @property
    def joint_limits(self) -> np.ndarray:
        """(6, 2) rad, the limits the safety layer enforces."""
        return self.connection.guard.joint_limits.copy()

    @property
    def protective_stop(self) -> str | None:
        """The latched stop reason, or None."""
        return self.connection.guard.stopped

    def clear_protective_stop(self) -> None:
        """After the stop was cleared on the robot: check the state and release the latch."""
        self._require()
        self.connection.guard.clear(self.connection.state())

    def recover_protective_stop(self, confirm: Callable[[str], bool] | None = None) -> None:
        """The operator's recovery path after a protective stop, over the dashboard server.

        Reads the safety status; a protective stop is unlocked only after ``confirm(question)``
        (default: :func:`ask_operator` on the terminal) agrees, and not before
        ``robot.protective_stop_wait`` (UR's 5 s) after the stop latched here: the controller
        refuses earlier unlocks and they are retried every 0.25 s. Then the safety popup is
        closed, the state stream must show the arm healthy, and the latch is released. Other
        stops (emergency, safeguard, fault) cannot be cleared from here and raise
        :class:`ProtectiveStop`. Everything is bounded by ``robot.recovery_timeout``
        (:class:`HardwareTimeout`)."""
        self._require()
        conn, c = self.connection, self.cfg
        deadline = time.monotonic() + c.recovery_timeout
        with conn.dashboard() as dash:
            status = dash.safety_status()
            if status in rtde.SAFE_SAFETY_MODES:
                log.info("recovery: the controller reports no stop (%s)", SAFETY_STATUSES[status])
            elif status != 3:
                raise ProtectiveStop(
                    f"the robot is in {SAFETY_STATUSES.get(status, status)}, which cannot be "
                    "cleared remotely: release it on the pendant, then call "
                    "clear_protective_stop()")
            else:
                reason = conn.guard.stopped or "protective stop"
                question = (f"The UR5 is in a protective stop ({reason}). Inspect its cause and "
                            "make the cell safe first. Unlock the protective stop now? [y/N] ")
                if not (confirm or ask_operator)(question):
                    raise ProtectiveStop("the protective stop stays locked: the operator did not "
                                         "confirm unlocking it")
                stopped_at = conn.guard.latched_at or time.monotonic()
                wait = stopped_at + c.protective_stop_wait - time.monotonic()
                if wait > 0:
                    log.info("recovery: waiting %.1f s (UR: 5 s after a protective stop)", wait)
                    time.sleep(min(wait, max(0.0, deadline - time.monotonic())))
                while not dash.unlock_protective_stop():
                    if time.monotonic() + UNLOCK_RETRY > deadline:
                        raise HardwareTimeout(
                            f"the controller kept refusing to unlock the protective stop for "
                            f"{c.recovery_timeout} s (robot.recovery_timeout)")
                    time.sleep(UNLOCK_RETRY)
                dash.close_safety_popup()
                log.warning("protective stop unlocked by the operator")
        st = conn.state()
        while stop_reason(st) is not None:
            if time.monotonic() > deadline:
                raise HardwareTimeout(f"after unlocking, the robot still reports a stop "
                                      f"({stop_reason(st)}) after {c.recovery_timeout} s")
            st = conn.next_state(st.seq)
        conn.guard.clear(st)

    # -- motion -------------------------------------------------------------------------------

    def sample(self, trajectory: JointTrajectory, dt: float) -> tuple[np.ndarray, ...]:
        """(t, q, qd, qdd) of ``trajectory`` every ``dt`` s, last sample at its end."""
        duration = float(trajectory.duration)
        if not math.isfinite(duration) or duration < 0:
            raise ValueError(f"trajectory duration must be finite and >= 0, got {duration}")
        n = max(1, math.ceil(duration / dt - 1e-9))
        t = np.linspace(0.0, duration, n + 1)
        q, qd, qdd = (np.empty((n + 1, 6)) for _ in range(3))
        for i, ti in enumerate(t):
            q[i], qd[i], qdd[i] = (np.asarray(x, dtype=np.float64).reshape(6)
                                   for x in trajectory.at(float(ti)))
        return t, q, qd, qdd

    def script_for(self, t: np.ndarray, q: np.ndarray) -> list[str]:
        """URScript lines that track the samples ``(t, q)`` (see module docstring)."""
        c = self.cfg
        lines: list[str] = []
        if c.execute_mode == "servoj":
            for i in range(1, len(t)):
                lines.append(us.servoj(q[i], t[i] - t[i - 1], c.servo_lookahead, c.servo_gain))
        else:
            step = max(1, int(round(c.movej_waypoint_dt / max(t[1] - t[0], 1e-9)))) \
                if len(t) > 1 else 1
            idx = list(range(step, len(t) - 1, step)) + [len(t) - 1]
            prev = 0
            for k, i in enumerate(idx):
                blend = c.movej_blend if k < len(idx) - 1 else 0.0
                lines.append(us.movej(q[i], a=c.safety.max_joint_acceleration,
                                      v=c.safety.max_joint_velocity, t=t[i] - t[prev], r=blend))
                prev = i
        return lines

    def execute(self, trajectory: JointTrajectory, stop_on_contact: bool = False) -> None:
        """Send ``trajectory`` (module docstring) and wait until the arm rests at its end.

        ``stop_on_contact`` with ``contact_stop_force > 0``: the program first zeroes the TCP
        force estimate (``zero_ftsensor()``, so the tool's weight and the estimate's offset do
        not count); when ``|actual_TCP_force|`` (force part) exceeds the threshold in the RTDE
        stream, ``stopj`` is sent, the arm is awaited at rest and ``ContactStop`` raised. The
        reaction takes one state period plus a script round trip (about 10-20 ms at 125 Hz):
        descend slowly enough for that."""
        self._require()
        conn = self.connection
        conn.guard.require_clear()
        dt = 1.0 / self.cfg.servo_rate
        t, q, qd, qdd = self.sample(trajectory, dt)
        conn.guard.check_samples(t, q, qd, qdd)
        state = conn.state()
        conn.guard.check_state(state)
        q_now = np.asarray(state["actual_q"], dtype=np.float64)
        gap = np.abs(q_now - q[0])
        if self.cfg.dry_run:  # the arm does not move in a dry run: later segments start elsewhere
            gap = np.zeros(6)
        if gap.max() > self.cfg.safety.start_tolerance:
            j = int(np.argmax(gap))
            raise HardwareError(
                f"trajectory starts {gap[j]:.3f} rad away from the arm on joint {j} (limit "
                f"robot.safety.start_tolerance={self.cfg.safety.start_tolerance}); plan it from "
                "arm.joint_positions()")
        if float(t[-1]) < 0.5 * dt and np.abs(q_now - q[-1]).max() <= self.cfg.joint_tolerance:
            return  # nothing to move
        guard = self.cfg.contact_stop_force if stop_on_contact else 0.0
        lines = self.script_for(t, q)
        if guard > 0:
            lines = [us.zero_ftsensor(), *lines]
        self._run(lines, q[-1], float(t[-1]), "trajectory", contact_force=guard)

    def _run(self, lines: list[str], goal: np.ndarray, nominal: float, what: str,
             contact_force: float = 0.0) -> None:
        conn = self.connection
        sent_at, token = conn.send_program(lines, "pushgrasp_motion")
        if self.cfg.dry_run:
            return
        tol, still = self.cfg.joint_tolerance, self.cfg.still_velocity
        touched: list[float] = []

        def done(st, finished: bool) -> bool:
            if contact_force > 0:
                force = float(np.linalg.norm(np.asarray(st["actual_TCP_force"])[:3]))
                if force > contact_force and int(st[conn.done_field]) == -token:
                    touched.append(force)
                    return True
            reached = np.abs(np.asarray(st["actual_q"]) - goal).max() <= tol
            resting = np.abs(np.asarray(st["actual_qd"])).max() <= still
            return bool(finished and reached and resting)

        c = self.cfg
        st = conn.wait_until(done, what, token, sent_at.seq,
                             nominal / c.speed_fraction + c.start_timeout + c.settle_timeout)
        if touched:
            self.stop()
            self._await_rest(st, what)
            raise ContactStop(f"{what}: stopped on contact, TCP force {touched[0]:.1f} N over "
                              f"robot.contact_stop_force={contact_force:g} N")

    def _await_rest(self, st, what: str) -> None:
        """Follow the state stream until every joint speed is under ``still_velocity``."""
        conn, c = self.connection, self.cfg
        deadline = time.monotonic() + c.settle_timeout
        while np.abs(np.asarray(st["actual_qd"])).max() > c.still_velocity:
            if time.monotonic() > deadline:
                raise HardwareTimeout(f"{what}: the arm did not come to rest within "
                                      f"{c.settle_timeout} s of stopj after a contact")
            st = conn.next_state(st.seq)
            conn.guard.check_state(st)

    def movej(self, q: np.ndarray, v: float = 1.05, a: float = 1.4) -> None:
        """Joint move with the controller's own trapezoidal profile (checked like ``execute``:
        the straight joint-space line is sampled for the safe box)."""
        self._require()
        conn = self.connection
        conn.guard.require_clear()
        goal = np.asarray(q, dtype=np.float64).reshape(6)
        start = self.joint_positions()
        s = self.cfg.safety
        if v > s.max_joint_velocity or a > s.max_joint_acceleration:
            raise SpeedLimitExceeded(f"movej v={v}, a={a} over the caps "
                                     f"({s.max_joint_velocity}, {s.max_joint_acceleration})")
        u = np.linspace(0.0, 1.0, 51)
        path = start + u[:, None] * (goal - start)
        dist = float(np.abs(goal - start).max())
        nominal = dist / v + v / a if dist > 0 else 0.0
        conn.guard.check_samples(u * max(nominal, 1e-3), path)
        self._run([us.movej(goal, a=a, v=v)], goal, nominal, "movej")

    def movel(self, T_base_tool0: np.ndarray, v: float = 0.25, a: float = 1.2) -> None:
        """Straight-line move of the flange ``tool0`` to a 4x4 pose (the controller's own
        ``movel``; the program sets a zero TCP first). The line is sampled and every sample
        checked against the safe box; completion: the measured flange within 1 mm of the pose,
        joints still."""
        self._require()
        conn = self.connection
        conn.guard.require_clear()
        T1 = np.asarray(T_base_tool0, dtype=np.float64)
        if T1.shape != (4, 4) or not np.all(np.isfinite(T1)):
            raise ValueError(f"movel target must be a finite 4x4 pose, got shape {T1.shape}")
        if v > self.cfg.safety.max_tcp_velocity:
            raise SpeedLimitExceeded(f"movel v={v} m/s over robot.safety.max_tcp_velocity="
                                     f"{self.cfg.safety.max_tcp_velocity}")
        T0 = self.tcp_pose()
        rel = np.eye(4)
        rel[:3, :3] = T0[:3, :3].T @ T1[:3, :3]
        r = us.pose_to_vector(rel)  # relative rotation as a rotation vector (r[3:])
        for u in np.linspace(0.0, 1.0, 51):
            T = np.eye(4)
            T[:3, 3] = T0[:3, 3] + u * (T1[:3, 3] - T0[:3, 3])
            T[:3, :3] = T0[:3, :3] @ us.vector_to_pose(np.r_[0, 0, 0, u * r[3:]])[:3, :3]
            conn.guard.check_pose(T, f"movel sample u={u:.2f}")
        length = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        nominal = length / v + v / a if length > 0 else 0.0
        sent_at, token = conn.send_program(
            [f"set_tcp({us.fmt_pose(np.zeros(6))})", us.movel(T1, a=a, v=v)], "pushgrasp_motion")
        if self.cfg.dry_run:
            return
        still = self.cfg.still_velocity

        def done(st, finished: bool) -> bool:
            Tm = dh.fk(np.asarray(st["actual_q"], dtype=np.float64))
            reached = np.linalg.norm(Tm[:3, 3] - T1[:3, 3]) <= 1e-3
            resting = np.abs(np.asarray(st["actual_qd"])).max() <= still
            return bool(finished and reached and resting)

        c = self.cfg
        conn.wait_until(done, "movel", token, sent_at.seq,
                        nominal / c.speed_fraction + c.start_timeout + c.settle_timeout)

    def stop(self) -> None:
        """``stopj`` now (not sent while a protective stop is latched: the arm is stopped)."""
        self._require()
        if self.connection.guard.stopped is not None:
            return
        self.connection.script.send(
            us.program([us.stopj(self.cfg.stop_deceleration)], "pushgrasp_stop"))
