"""The twin's cell as ``pushgrasp-calibrate`` needs it: an arm carrying the checkerboard, and the
real camera adapter reading the twin's D435 through the RealSense SDK.

``TwinCalibrationCell(world, arm, twin_camera, camera_cfg)``:

- ``world``: the MuJoCo cell (a ``SimWorld`` built with
  ``hal.sim.calibration_target.checkerboard_hook``), whose camera renders the frames; on
  ``robot=twin`` its state is read only under the twin's world lock (``TwinCell.lock``);
- ``arm``: any :class:`~pushgrasp.hal.interfaces.Arm` that moves that world's UR5: on
  ``robot=twin`` the real adapter (``UR5Arm``) sending URScript to the twin's controller
  (:func:`twin_calibration_cell`); ``world.arm`` where no controller runs
  (:meth:`TwinCalibrationCell.without_controller`). The flow is the same; only the arm differs;
- ``camera``: a :class:`~pushgrasp.hal.real.camera.RealSenseCamera` over ``twin_camera`` (a
  :class:`~pushgrasp.hal.twin.camera.TwinCamera` of ``world.camera``), measuring in its own frame
  (no pose file, no depth correction applied), as ``pushgrasp-calibrate`` reads a D435; its
  ``pose`` is the twin's configured camera pose, used only to aim the board;
- ``true_camera_pose``: the twin's true ``T_base_cam``, which the calibration app compares its
  solution with (a real cell has none).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from pushgrasp.hal.interfaces import Arm
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.config import CameraConfig
from pushgrasp.hal.twin.camera import TwinCamera, require_true_render

__all__ = ["TwinCalibrationCell", "twin_calibration_cell"]


class TwinCalibrationCell:
    """Arm + SDK camera of the twin for calibration (see module docstring)."""

    camera_pose_known = True  # the twin's camera has a configured pose to aim the board at

    def __init__(self, world, arm: Arm, twin_camera: TwinCamera,
                 camera_cfg: CameraConfig | None = None,
                 on_close: Callable[[], None] | None = None) -> None:
        require_true_render(world)
        self.world = world
        self.arm = arm
        self.twin_camera = twin_camera
        self.camera = RealSenseCamera(camera_cfg or CameraConfig(),
                                      T_base_cam=np.asarray(twin_camera.true_pose, dtype=float),
                                      frame_source=twin_camera)
        self._on_close = on_close

    @classmethod
    def without_controller(cls, world, camera_cfg: CameraConfig | None = None,
                           clock: Callable[[], float] = time.monotonic) -> TwinCalibrationCell:
        """The simulation's own arm (``world.arm``) with the twin's SDK camera."""
        require_true_render(world)
        cell = cls(world, world.arm, TwinCamera(world.camera, clock=clock), camera_cfg)
        cell._on_close = cell.twin_camera.close
        return cell

    @property
    def true_camera_pose(self) -> np.ndarray:
        """The twin's true ``T_base_cam`` (4x4)."""
        return self.twin_camera.true_pose

    def close(self) -> None:
        self.camera.disconnect()
        if self._on_close is not None:
            self._on_close()


def twin_calibration_cell(cfg, seed: int, spec_hook) -> TwinCalibrationCell:
    """``robot=twin``: the twin (``TwinCell``, its controller started) with ``spec_hook`` (the
    board) in its MuJoCo cell; the board is moved by ``UR5Arm`` over URScript and seen through
    the SDK. ``close()`` stops the controller."""
    from pushgrasp.hal.twin.cell import TwinCell

    twin = TwinCell(cfg, seed=seed, spec_hook=spec_hook)
    try:
        camera_cfg = replace(twin.real_cfg.camera, pose_file="")
        return TwinCalibrationCell(twin.world, twin.arm, twin.twin_camera, camera_cfg,
                                   on_close=twin.close)
    except BaseException:
        twin.close()
        raise
