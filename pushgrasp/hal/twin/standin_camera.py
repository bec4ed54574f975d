"""A stand-in for the twin's camera: the MuJoCo render of the twin's world, read directly.

The twin's camera proper is a ``pyrealsense2`` software_device fed by these renders and read by
``RealSenseCamera`` through the SDK (``hal.twin.camera``). Until it is part of the twin,
:class:`RenderStandInCamera` gives the same pixels without the SDK path: ``SimCamera.read`` of
the twin's world, under the controller's lock so the physics thread never steps mid-render.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pushgrasp.hal.interfaces import Camera, CameraIntrinsics, RGBDFrame


class RenderStandInCamera(Camera):
    """The twin world's ``SimCamera`` behind the controller's lock (see module docstring)."""

    def __init__(self, sim_camera: Any, lock: Any) -> None:
        self._camera = sim_camera
        self._lock = lock

    def connect(self) -> None:
        self._camera.connect()

    def disconnect(self) -> None:
        with self._lock:
            self._camera.disconnect()

    @property
    def is_connected(self) -> bool:
        return self._camera.is_connected

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._camera.intrinsics

    @property
    def pose(self) -> np.ndarray:
        with self._lock:
            return self._camera.pose

    def read(self) -> RGBDFrame:
        with self._lock:
            return self._camera.read()
