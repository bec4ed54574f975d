"""Rotations of the object library: extrinsic x-y-z Euler angles, rotation matrices and MuJoCo's
(w, x, y, z) quaternions, and a uniformly random orientation.

``euler = (rx, ry, rz)`` in radians, extrinsic x-y-z: ``R = Rz(rz) Ry(ry) Rx(rx)``, the
roll-pitch-yaw of ``kinematics.rotations`` (the test-case
files' V-REP angles compose the other way round: ``testcases.vrep_euler_to_matrix``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from pushgrasp.kinematics.rotations import rpy_matrix


def euler_to_matrix(euler: Sequence[float] | np.ndarray) -> np.ndarray:
    """R = Rz(rz) @ Ry(ry) @ Rx(rx) for ``euler = (rx, ry, rz)`` in radians
    (``kinematics.rotations.rpy_matrix``)."""
    rx, ry, rz = (float(a) for a in euler)
    return rpy_matrix(rx, ry, rz)


def matrix_to_euler(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`euler_to_matrix` (ry in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=np.float64)
    ry = math.asin(float(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        rx = math.atan2(R[2, 1], R[2, 2])
        rz = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in rz
        rx = 0.0
        rz = math.atan2(-R[0, 1], R[1, 1])
    return (rx, ry, rz)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of the rotation matrix ``R``."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


def euler_to_quat(euler: Sequence[float]) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of the extrinsic x-y-z Euler angles."""
    return matrix_to_quat(euler_to_matrix(euler))


def random_euler(rng: np.random.Generator) -> tuple[float, float, float]:
    """A uniformly random orientation (uniform quaternion) as Euler angles."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return matrix_to_euler(R.reshape(3, 3))
