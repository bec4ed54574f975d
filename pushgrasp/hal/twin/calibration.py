"""The twin's cell as ``pushgrasp-calibrate`` needs it: an arm carrying the checkerboard, and the
real camera adapter reading the twin's D435 through the RealSense SDK.

``TwinCalibrationCell(world, arm, camera_cfg, clock)``:

- ``world``: the MuJoCo cell (a ``SimWorld`` built with
  ``hal.sim.calibration_target.checkerboard_hook``), whose camera renders the frames;
- ``arm``: any :class:`~pushgrasp.hal.interfaces.Arm` that moves that world's UR5: the real
  adapter (``UR5Arm``) talking URScript to the twin's controller, or ``world.arm`` where no
  controller runs (the calibration flow is the same; only the arm is swapped);
- ``camera``: a :class:`~pushgrasp.hal.real.camera.RealSenseCamera` over a
  :class:`~pushgrasp.hal.twin.camera.TwinCamera` of ``world.camera``, measuring in its own frame
  (no pose file, no depth correction applied), as ``pushgrasp-calibrate`` reads a D435; its
  ``pose`` is the twin's configured camera pose, used only to aim the board;
- ``true_camera_pose``: the twin's true ``T_base_cam``, which the calibration app compares its
  solution with (a real cell has none).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numpy as np

from pushgrasp.hal.interfaces import Arm
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.config import CameraConfig
from pushgrasp.hal.twin.camera import TwinCamera

__all__ = ["TwinCalibrationCell"]


class TwinCalibrationCell:
    """Arm + SDK camera of the twin for calibration (see module docstring)."""

    camera_pose_known = True  # the twin's camera has a configured pose to aim the board at

    def __init__(self, world, arm: Arm, camera_cfg: CameraConfig | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 lock: contextlib.AbstractContextManager | None = None) -> None:
        if getattr(world.cfg.camera, "pose_file", None) is not None:
            raise ValueError("the twin's MuJoCo camera renders the truth: leave its "
                             "camera.pose_file null (the calibrated pose belongs to the SDK "
                             f"camera, robot.camera.pose_file), got {world.cfg.camera.pose_file}")
        self.world = world
        self.arm = arm
        self.twin_camera = TwinCamera(world.camera, clock=clock, lock=lock)
        self.camera = RealSenseCamera(camera_cfg or CameraConfig(),
                                      T_base_cam=np.asarray(world.camera.pose, dtype=float),
                                      frame_source=self.twin_camera)

    @property
    def true_camera_pose(self) -> np.ndarray:
        """The twin's true ``T_base_cam`` (4x4)."""
        return self.twin_camera.true_pose

    def close(self) -> None:
        self.camera.disconnect()
        self.twin_camera.close()
