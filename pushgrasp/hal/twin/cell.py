"""``TwinCell``: the digital twin of the cell, built from a :class:`TwinConfig`.

The composition of the fake controller (``hal.fake``), the MuJoCo cell (``hal.sim``) as its
plant (:class:`~pushgrasp.hal.twin.plant.MujocoPlant`) and the real adapters (``hal.real``),
which talk to it over loopback RTDE, URScript and the dashboard exactly as to a UR5 and never
know it is a twin. The controller starts (binding its ports) when the cell is built; the adapters
connect on ``connect()``. ``.arm`` (:class:`UR5Arm`), ``.gripper`` (:class:`RG2Gripper`),
``.camera`` (:class:`RealSenseCamera` reading the twin's D435, a software_device fed by MuJoCo
renders: :class:`~pushgrasp.hal.twin.camera.TwinCamera`, stamped with the controller's clock;
the renders are of a copy of the MuJoCo state taken under the controller's lock),
``.workspace``, ``.scene`` (:class:`~pushgrasp.hal.twin.scene.TwinScene`, the twin's
side channel to its table), ``.controller`` and ``.world`` (for tests and faults).

After a faulted action the workcell asks the scene to recover; the twin first brings the robot
back as an operator would (:meth:`TwinCell.recover_robot`): the adapters reconnect if the
connection broke, a protective stop is unlocked over the dashboard after UR's 5 s (the operator's
confirmation asked on the terminal, or given by ``confirm_unlock``), and a program the controller
still runs is stopped.
"""

from __future__ import annotations

import logging
import os
from dataclasses import replace

from pushgrasp.hal.fake.controller import FakeURController
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.arm import UR5Arm, ask_operator
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.gripper import RG2Gripper
from pushgrasp.hal.sim.model import SpecHook
from pushgrasp.hal.sim.world import SimWorld
from pushgrasp.hal.twin.camera import StateCopyCamera, TwinCamera
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.hal.twin.plant import MujocoPlant
from pushgrasp.hal.twin.scene import TwinScene

log = logging.getLogger(__name__)


class TwinCell:
    """The MuJoCo cell behind a UR controller's protocols, driven by the real adapters."""

    def __init__(self, cfg: TwinConfig | None = None, seed: int = 0,
                 spec_hook: SpecHook | None = None) -> None:
        self.cfg = cfg = cfg if cfg is not None else TwinConfig()
        self.world = SimWorld(cfg.sim, seed=seed, spec_hook=spec_hook)
        g = cfg.real.gripper
        self.plant = MujocoPlant(self.world, cfg.controller_rate, g.volts_closed, g.volts_open)
        self.controller = FakeURController(
            rate=cfg.controller_rate, plant=self.plant, time_scale=cfg.time_scale,
            rtde_port=cfg.rtde_port, script_port=cfg.script_port,
            dashboard_port=cfg.dashboard_port)
        self.controller.force_limit = float(cfg.force_limit)
        self.controller.start()
        c = self.controller
        #: The adapters' config: the twin's loopback ports; waits that count controller time
        #: (UR's 5 s after a protective stop) scaled to wall time.
        self.real_cfg = replace(
            cfg.real, host="127.0.0.1", rtde_port=c.rtde_port, script_port=c.script_port,
            dashboard_port=c.dashboard_port,
            rtde_frequency=min(float(cfg.real.rtde_frequency), float(cfg.controller_rate)),
            protective_stop_wait=cfg.real.protective_stop_wait / cfg.time_scale)
        self.arm = UR5Arm(self.real_cfg)
        self.gripper = RG2Gripper(self.real_cfg, connection=self.arm.connection)
        # renders of a copy of the state taken under the lock: the 500 Hz loop never waits for
        # a render
        self.twin_camera = TwinCamera(StateCopyCamera(self.world, c.lock),
                                      clock=lambda: c.timestamp)
        self.camera = self._sdk_camera()
        self.workspace = self.world.workspace
        self.scene = TwinScene(self.world.scene, c, self.plant, self.recover_robot)

    def _sdk_camera(self) -> RealSenseCamera:
        """``RealSenseCamera`` on the twin's D435. Its pose comes from
        ``robot.real.camera.pose_file`` when that file exists (written by
        ``pushgrasp-calibrate robot=twin``), as on the real cell; without one, from the twin's
        true camera pose (a twin, unlike a robot, knows it), with a warning."""
        cam_cfg = self.real_cfg.camera
        if cam_cfg.pose_file and os.path.exists(cam_cfg.pose_file):
            return RealSenseCamera(cam_cfg, frame_source=self.twin_camera)
        log.warning("twin: no camera pose file %r; using the twin's true camera pose (write one "
                    "with pushgrasp-calibrate robot=twin)", cam_cfg.pose_file)
        return RealSenseCamera(cam_cfg, T_base_cam=self.twin_camera.true_pose,
                               frame_source=self.twin_camera)

    @property
    def true_camera_pose(self):
        """The twin's true ``T_base_cam`` (4x4), which calibration is compared with."""
        return self.twin_camera.true_pose

    # -- devices ------------------------------------------------------------------------------

    def connect(self) -> None:
        self.arm.connect()
        self.gripper.connect()
        self.camera.connect()

    def disconnect(self) -> None:
        self.camera.disconnect()
        self.gripper.disconnect()
        self.arm.disconnect()

    def close(self) -> None:
        """Disconnect the adapters and stop the controller (its threads and ports)."""
        self.disconnect()
        self.twin_camera.close()
        self.controller.close()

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
        if not conn.healthy:
            log.warning("twin: reconnecting to the controller")
            conn.reconnect()
        confirm = (lambda question: True) if self.cfg.confirm_unlock else ask_operator
        self.arm.recover_protective_stop(confirm=confirm)
        state = conn.state()
        if int(state["runtime_state"]) != rtde.RUNTIME_STOPPED:  # a program still runs
            self.arm.stop()
