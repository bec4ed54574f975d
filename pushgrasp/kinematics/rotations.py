"""Roll-pitch-yaw angles as rotation matrices: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

The one convention of the package for three angles about fixed axes (extrinsic x-y-z): the
object library's Euler angles (``hal.sim.rotations``) and the calibration board's mount
(``perception.calibration``) both use it. It is URDF's and Pinocchio's ``rpy``.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll), angles in radians."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
