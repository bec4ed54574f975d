"""``TwinCell``: the digital twin of the cell, built from a :class:`TwinConfig`.

The composition of the fake controller (``hal.fake``), the MuJoCo cell (``hal.sim``) as its
plant (:class:`~pushgrasp.hal.twin.plant.MujocoPlant`) and the real adapters (``hal.real``),
which talk to it over loopback RTDE, URScript and the dashboard exactly as to a UR5 and never
know it is a twin. The controller starts (binding its ports) when the cell is built; the
adapters connect on ``connect()``. ``.arm`` (:class:`UR5Arm`), ``.gripper`` (:class:`RG2Gripper`),
``.camera`` (:class:`RealSenseCamera` over the twin's software_device), ``.workspace``,
``.scene`` (:class:`~pushgrasp.hal.twin.scene.TwinScene`, the twin's side channel to its table),
``.controller`` and ``.world`` (for tests and faults), and ``.lock``: the one lock of the twin's
MuJoCo world (the controller's), which the controller's thread holds through every tick and
every reader elsewhere takes: the scene and the camera's state copy take it themselves; whoever
reads ``.world`` or ``.plant`` holds it. ``check_lock=True`` (tests) makes an unlocked read of
the world raise (``hal.twin.lock``).

After a faulted action the workcell asks the scene to recover; the twin first brings the robot
back as an operator would (:meth:`TwinCell.recover_robot`): the adapters reconnect if the
connection broke, an arm powered off (a rebooted controller) is powered on and its brakes
released over the dashboard, a protective stop is unlocked over the dashboard after UR's 5 s
(the operator's confirmation asked on the terminal, or given by ``confirm_unlock``), and a
program the controller still runs is stopped.
"""

from __future__ import annotations

import atexit
import logging
import sys
import threading
import time
import weakref
from dataclasses import replace

from pushgrasp.hal.fake.controller import FakeURController
from pushgrasp.hal.interfaces import HardwareTimeout
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.arm import UR5Arm, ask_operator
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.cell import RealCell
from pushgrasp.hal.real.connection import URConnection
from pushgrasp.hal.real.gripper import RG2Gripper
from pushgrasp.hal.sim.model import SpecHook
from pushgrasp.hal.sim.world import SimWorld
from pushgrasp.hal.twin.camera import StateCopyCamera, TwinCamera
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.hal.twin.lock import check_world_lock
from pushgrasp.hal.twin.plant import MujocoPlant
from pushgrasp.hal.twin.scene import TwinScene

log = logging.getLogger(__name__)


class TwinCell:
    """The MuJoCo cell behind a UR controller's protocols, driven by the real adapters."""

    def __init__(self, cfg: TwinConfig | None = None, seed: int = 0,
                 spec_hook: SpecHook | None = None, check_lock: bool = False) -> None:
        self.cfg = cfg = cfg if cfg is not None else TwinConfig()
        self.world = SimWorld(cfg.sim, seed=seed, spec_hook=spec_hook)  # hook: e.g. the board
        g = cfg.real.gripper
        self.plant = MujocoPlant(self.world, cfg.controller_rate, g.volts_closed, g.volts_open)
        self.controller = FakeURController(
            rate=cfg.controller_rate, plant=self.plant, time_scale=cfg.time_scale,
            rtde_port=cfg.rtde_port, script_port=cfg.script_port,
            dashboard_port=cfg.dashboard_port, realtime_priority=cfg.realtime_priority)
        self.controller.force_limit = float(cfg.force_limit)
        _SWITCH.hold(cfg.switch_interval)
        self._holds_switch = True
        try:
            self.controller.start()
        except BaseException:
            self._release_switch()
            raise
        c = self.controller
        #: The adapters' config: the twin's loopback ports; waits that count the twin's time
        #: (UR's 5 s after a protective stop, the camera's frame timeout, the RG2's settle time
        #: and its timeout, after which a grasp lifts whatever the fingers hold) scaled to wall
        #: time.
        cam, grip = cfg.real.camera, cfg.real.gripper
        self.real_cfg = replace(
            cfg.real, host="127.0.0.1", rtde_port=c.rtde_port, script_port=c.script_port,
            dashboard_port=c.dashboard_port,
            rtde_frequency=min(float(cfg.real.rtde_frequency), float(cfg.controller_rate)),
            protective_stop_wait=cfg.real.protective_stop_wait / cfg.time_scale,
            camera=replace(cam, timeout_ms=max(1, round(cam.timeout_ms / cfg.time_scale))),
            gripper=replace(grip, timeout=grip.timeout / cfg.time_scale,
                            settle_time=grip.settle_time / cfg.time_scale))
        #: The real cell's devices on the twin's ports; its D435 is a RealSense software_device
        #: of MuJoCo renders stamped with the controller's clock, read by the real adapter
        #: through the SDK, its pose the calibrated one of ``real.camera.pose_file``, or the
        #: twin's true pose where that is "". The renders are of a copy of the MuJoCo state
        #: taken under the controller's lock: its loop waits for the copy, never for a render.
        self.devices = RealCell(self.real_cfg)
        with c.lock:  # the controller's thread steps the world from here on
            if check_lock:  # any unlocked read of the world raises from here on (tests)
                check_world_lock(self.world, c.lock)
            copy_camera = StateCopyCamera(self.world, c.lock)
        self.twin_camera = TwinCamera(copy_camera, clock=lambda: c.timestamp)
        # the controller's thread steps the world from here on: read it through the state copy,
        # taken under the controller's lock (an unlocked mj_forward beside its mj_step corrupts
        # MuJoCo's stack: "mj_copyDataVisual: ... stack is in use", or a segmentation fault)
        truth = None if cam.pose_file else self.twin_camera.true_pose
        self.devices.camera = RealSenseCamera(self.real_cfg.camera, T_base_cam=truth,
                                              frame_source=self.twin_camera)
        self.arm: UR5Arm = self.devices.arm
        self.gripper: RG2Gripper = self.devices.gripper
        self.camera: RealSenseCamera = self.devices.camera
        self.workspace = self.world.workspace
        self.scene = TwinScene(self.world.scene, c, self.plant, self.recover_robot)
        # an app that only disconnects still stops the physics thread before MuJoCo unloads
        atexit.register(_close_at_exit, weakref.ref(self))

    @property
    def lock(self):
        """The twin's world lock (the controller's, held through every tick): hold it around
        any read or change of ``world`` or ``plant`` outside the controller's thread; ``scene``
        and the camera take it themselves."""
        return self.controller.lock

    @property
    def true_camera_pose(self):
        """The twin's true ``T_base_cam`` (4x4), which calibration is compared with."""
        return self.twin_camera.true_pose

    # -- devices ------------------------------------------------------------------------------

    def connect(self) -> None:
        self.devices.connect()

    def disconnect(self) -> None:
        self.devices.disconnect()

    def close(self) -> None:
        """Disconnect the adapters, close the camera device and stop the controller (its
        threads and ports)."""
        self.disconnect()
        self.twin_camera.close()
        self.controller.close()
        self._release_switch()

    def _release_switch(self) -> None:
        if self._holds_switch:
            self._holds_switch = False
            _SWITCH.release(self.cfg.switch_interval)

    def __enter__(self) -> TwinCell:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- recovery -----------------------------------------------------------------------------

    def recover_robot(self) -> None:
        """What the operator does after a faulted action, through the robot's own interfaces
        (see module docstring). Raises the adapters' errors if the robot cannot be brought
        back."""
        conn = self.arm.connection
        if not self.arm.holds_connection:
            return  # the adapters are not connected: nothing to bring back
        if not conn.healthy:
            log.warning("twin: reconnecting to the controller")
            conn.reconnect()
        if int(_fresh_state(conn)["robot_mode"]) != rtde.ROBOT_MODE_RUNNING:  # a reboot
            log.warning("twin: powering the arm on and releasing its brakes (dashboard)")
            with conn.dashboard() as dash:
                dash.power_on()
                dash.brake_release()
            deadline = time.monotonic() + self.real_cfg.recovery_timeout
            st = conn.state()
            while int(st["robot_mode"]) != rtde.ROBOT_MODE_RUNNING:
                if time.monotonic() > deadline:
                    raise HardwareTimeout("twin: the arm did not come up running after power "
                                          f"on and brake release within "
                                          f"{self.real_cfg.recovery_timeout} s")
                st = conn.next_state(st.seq)
        confirm = (lambda question: True) if self.cfg.confirm_unlock else ask_operator
        self.arm.recover_protective_stop(confirm=confirm)
        state = _fresh_state(conn)
        if int(state["runtime_state"]) != rtde.RUNTIME_STOPPED:  # a program still runs
            self.arm.stop()


class _SwitchInterval:
    """Python's thread switch interval held at most a given value while any twin is open
    (``TwinConfig.switch_interval``); the value before the first hold returns after the last."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holds: list[float] = []
        self._before = sys.getswitchinterval()

    def hold(self, seconds: float) -> None:
        with self._lock:
            if not self._holds:
                self._before = sys.getswitchinterval()
            self._holds.append(float(seconds))
            sys.setswitchinterval(min(self._before, *self._holds))

    def release(self, seconds: float) -> None:
        with self._lock:
            if float(seconds) in self._holds:
                self._holds.remove(float(seconds))
            sys.setswitchinterval(min(self._before, *self._holds) if self._holds
                                  else self._before)


_SWITCH = _SwitchInterval()


def _close_at_exit(ref: weakref.ref) -> None:
    cell = ref()
    if cell is not None:
        cell.close()


def _fresh_state(conn: URConnection) -> rtde.State:
    """The controller's state, waiting for the next package if the last is stale (the stream
    pauses while the table is rebuilt under the controller's lock)."""
    try:
        return conn.state()
    except HardwareTimeout:
        return conn.next_state(conn.rtde.latest().seq)
