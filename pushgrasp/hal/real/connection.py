"""One controller connection (RTDE state + URScript channel + safety guard), shared by the arm
and the gripper.

``UR5Arm`` and ``RG2Gripper`` each hold a reference (``acquire``/``release``); the sockets close
when the last holder disconnects. ``acquire`` on a connection that broke (dropped, corrupt
stream) reconnects both channels, so ``arm.connect()`` after an error is the reconnect. The
safety latch lives here too, so a protective stop seen by either device blocks both, and it
survives reconnecting.

Every program goes through :meth:`URConnection.send_program`, which refuses (before any byte is
sent) while a stop is latched or the latest state is stale or shows a stop.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence

from pushgrasp.hal.interfaces import HardwareError, HardwareTimeout, NotConnected
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.real.dashboard import DashboardClient
from pushgrasp.hal.real.safety import SafetyGuard, state_int
from pushgrasp.kinematics import dh

log = logging.getLogger(__name__)


class URConnection:
    """RTDE client + URScript channel + :class:`SafetyGuard` for one controller."""

    def __init__(self, cfg: RealConfig) -> None:
        self.cfg = cfg
        self.guard = SafetyGuard(cfg.safety, dh.JOINT_LIMITS, dh.fk)
        self.outputs = self._output_names(cfg)
        self.rtde = self._make_rtde()
        self.script = self._make_script()
        self._holders = 0
        self._lock = threading.RLock()
        self._token = int(time.time() * 1000) % 1_000_000 * 1000
        self.done_field = f"output_int_register_{int(cfg.done_register)}"

    @staticmethod
    def _output_names(cfg: RealConfig) -> list[str]:
        names = list(rtde.DEFAULT_OUTPUTS)
        g = cfg.gripper
        extra = [g.width_field] if g.mode == "tool_io" else \
            [f"output_double_register_{int(g.urcap_width_register)}"]
        extra.append(f"output_int_register_{int(cfg.done_register)}")
        return names + [n for n in extra if n not in names]

    def _make_rtde(self) -> rtde.RTDEClient:
        c = self.cfg
        return rtde.RTDEClient(c.host, c.rtde_port, timeout=c.reply_timeout,
                               connect_timeout=c.connect_timeout, rt_priority=c.rtde_rt_priority)

    def _make_script(self) -> us.ScriptChannel:
        c = self.cfg
        return us.ScriptChannel(c.host, c.script_port, connect_timeout=c.connect_timeout,
                                dry_run=c.dry_run)

    def dashboard(self) -> DashboardClient:
        """A new (unconnected) client of the controller's dashboard server."""
        c = self.cfg
        return DashboardClient(c.host, c.dashboard_port, timeout=c.reply_timeout,
                               connect_timeout=c.connect_timeout)

    # -- lifecycle --------------------------------------------------------------------------

    @property
    def healthy(self) -> bool:
        return self.rtde.is_connected and self.script.is_connected

    def acquire(self) -> None:
        """Add a holder; open (or reopen, if broken) both channels."""
        with self._lock:
            if not self.healthy:
                self._open()
            self._holders += 1

    def reconnect(self) -> None:
        with self._lock:
            self._open()

    def release(self) -> None:
        with self._lock:
            self._holders = max(0, self._holders - 1)
            if self._holders == 0:
                self._close()

    def _open(self) -> None:
        self._close()
        self.rtde, self.script = self._make_rtde(), self._make_script()
        try:
            self.rtde.connect()
            version = self.rtde.controller_version
            if version is None:  # connect() asks for it; a None here is a client defect
                raise HardwareError(f"UR controller {self.cfg.host} connected over RTDE but "
                                    "reported no software version")
            major = version[0]
            if major < 5 and self.cfg.servo_rate > 125.0:
                raise HardwareError(
                    f"robot.servo_rate={self.cfg.servo_rate} Hz is faster than this CB3 "
                    f"controller's 125 Hz control cycle (software {major}.x); use 125")
            self.rtde.setup_outputs(self.outputs, self.cfg.rtde_frequency)
            self.rtde.start()
            self.rtde.wait_for_state(0, timeout=self.cfg.state_timeout)
            if self.cfg.speed_fraction < 1.0:
                slider = self.rtde.setup_inputs(["speed_slider_mask", "speed_slider_fraction"])
                self.rtde.send(slider, {"speed_slider_mask": 1,
                                        "speed_slider_fraction": self.cfg.speed_fraction})
            self.script.connect()
        except BaseException:
            self._close()
            raise
        v = self.rtde.controller_version
        log.info("connected to UR controller %s (software %s)", self.cfg.host,
                 ".".join(map(str, v)) if v else "?")

    def _close(self) -> None:
        self.script.disconnect()
        self.rtde.disconnect()

    # -- state --------------------------------------------------------------------------------

    def state(self) -> rtde.State:
        """The latest state, fresh within ``state_timeout`` (else :class:`HardwareTimeout`)."""
        if self._holders == 0:
            raise NotConnected(f"UR controller {self.cfg.host} is not connected; call "
                               "connect() first")
        self._raise_channel_errors()
        return self.rtde.latest(max_age=self.cfg.state_timeout)

    def next_state(self, after_seq: int) -> rtde.State:
        """Wait for a state newer than ``after_seq`` (bounded by ``state_timeout``)."""
        self._raise_channel_errors()
        return self.rtde.wait_for_state(after_seq, timeout=self.cfg.state_timeout)

    def _raise_channel_errors(self) -> None:
        err = self.script.error
        if err is not None:
            raise err

    # -- sending -------------------------------------------------------------------------------

    def send_program(self, lines: Sequence[str], name: str = "pushgrasp_cmd"
                     ) -> tuple[rtde.State, int]:
        """Send one program after the latch and state checks.

        The program's first statement writes ``-token`` and its last ``+token`` to
        ``done_register``, so the state stream says unambiguously that *this* program started
        and that it ran to its end (the runtime state alone cannot tell the tail of the previous
        program from the start of this one). Returns the state it was sent against (its ``seq``
        marks where to start waiting) and the token."""
        self.guard.require_clear()
        state = self.state()
        self.guard.check_state(state)
        self._token = self._token % (2**31 - 2) + 1
        token = self._token
        reg = self.cfg.done_register
        body = [us.write_output_integer_register(reg, -token), *lines,
                us.write_output_integer_register(reg, token)]
        self.script.send(us.program(body, name))
        return state, token

    def send_stop(self, reason: str) -> None:
        """Best effort ``stopj`` (after a timeout or lost state); never raises."""
        if self.guard.stopped is not None:
            return
        try:
            self.script.send(us.program([us.stopj(self.cfg.stop_deceleration)], "pushgrasp_stop"))
            log.warning("stopj sent: %s", reason)
        except HardwareError as exc:
            log.error("could not send stopj (%s): %s", reason, exc)

    def recent_messages(self) -> str:
        msgs = [m for m, _, _ in list(self.rtde.messages)[-3:]]
        return f" (controller says: {' | '.join(msgs)})" if msgs else ""

    def wait_until(self, done, what: str, token: int, after_seq: int,
                   total_timeout: float) -> rtde.State:
        """Follow the state stream until ``done(state, finished)`` is true, where ``finished``
        says the program wrote ``+token`` (ran to its end).

        Every state is checked for stops (:class:`ProtectiveStop`, latched). A program that
        started (wrote ``-token``) and stopped without finishing (aborted on the pendant, or a
        runtime error) latches a protective stop. :class:`HardwareTimeout` (after sending
        ``stopj``) when the program has not started within ``start_timeout`` or
        ``total_timeout`` passes.
        """
        t0 = time.monotonic()
        seq = after_seq
        started = False
        start_timeout = self.cfg.start_timeout
        while True:
            try:
                st = self.next_state(seq)
            except HardwareError:
                self.send_stop(f"state lost during {what}")
                raise
            seq = st.seq
            self.guard.check_state(st)
            elapsed = time.monotonic() - t0
            mark = state_int(st, self.done_field)
            finished = mark == token
            started = started or finished or mark == -token
            if done(st, finished):
                return st
            stopped = state_int(st, "runtime_state") == rtde.RUNTIME_STOPPED
            if started and not finished and stopped:
                raise self.guard.latch(
                    f"the program for {what} stopped before its end (stopped on the pendant, or "
                    f"a runtime error){self.recent_messages()}")
            if not started and elapsed > start_timeout:
                self.send_stop(f"{what} did not start")
                raise HardwareTimeout(
                    f"{what}: the controller did not run the program within {start_timeout} s"
                    f"{self.recent_messages()}")
            if elapsed > total_timeout:
                self.send_stop(f"{what} timed out")
                raise HardwareTimeout(
                    f"{what} did not complete within {total_timeout:.2f} s; stopj sent"
                    f"{self.recent_messages()}")


class SharedConnectionDevice:
    """Connect / disconnect for a device that holds one share of a :class:`URConnection`.

    The arm and the gripper talk through the same controller connection; each ``connect()``
    takes a share (the first opens it), each ``disconnect()`` gives one back (the last closes
    it), and a held but broken connection is reopened by ``connect()``. ``_on_connect`` runs
    once a share is newly taken.
    """

    connection: URConnection
    _holding: bool = False

    def connect(self) -> None:
        if self._holding:
            if not self.connection.healthy:
                self.connection.reconnect()
            return
        self.connection.acquire()
        self._holding = True
        try:
            self._on_connect()
        except BaseException:
            self.disconnect()
            raise

    def _on_connect(self) -> None:
        """Device-specific work after the connection is up (default: none)."""

    def disconnect(self) -> None:
        if self._holding:
            self._holding = False
            self.connection.release()

    @property
    def is_connected(self) -> bool:
        return self._holding and self.connection.healthy

    @property
    def holds_connection(self) -> bool:
        """Whether this device holds its share of the connection (connected, even if the
        connection broke since: ``connect()`` then reopens it)."""
        return self._holding

    def _require(self) -> None:
        if not self._holding:
            raise NotConnected(f"{type(self).__name__} is not connected; call connect() or use "
                               "it as a context manager")
