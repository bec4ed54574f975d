"""``kinematics.rotations.rpy_matrix`` against two oracles: the elementary rotations composed by
hand (Rz Ry Rx) and Pinocchio's ``rpy.rpyToMatrix``; and the two callers that share it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushgrasp.kinematics.rotations import rpy_matrix


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


ANGLES = np.random.default_rng(7).uniform(-math.pi, math.pi, size=(25, 3))


@pytest.mark.parametrize("rpy", ANGLES.tolist())
def test_rpy_matrix_is_rz_ry_rx_composed_by_hand(rpy):
    r, p, y = rpy
    np.testing.assert_allclose(rpy_matrix(r, p, y), _rz(y) @ _ry(p) @ _rx(r), atol=1e-12)


def test_rpy_matrix_is_pinocchios_rpy():
    pin = pytest.importorskip("pinocchio")
    for r, p, y in ANGLES:
        np.testing.assert_allclose(rpy_matrix(r, p, y), pin.rpy.rpyToMatrix(r, p, y),
                                   atol=1e-12)


def test_one_axis_turns_the_axes_it_should():
    # a quarter turn of yaw takes x to y; of pitch, z to x; of roll, y to z
    np.testing.assert_allclose(rpy_matrix(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rpy_matrix(0, math.pi / 2, 0) @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rpy_matrix(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_the_object_library_and_the_calibration_mount_share_it():
    pytest.importorskip("mujoco")
    from pushgrasp.hal.sim.rotations import euler_to_matrix
    from pushgrasp.perception.calibration import target_transform
    from pushgrasp.perception.config import TargetConfig

    for r, p, y in ANGLES[:5]:
        np.testing.assert_allclose(euler_to_matrix((r, p, y)), _rz(y) @ _ry(p) @ _rx(r),
                                   atol=1e-12)
        T = target_transform(TargetConfig(mount_rpy=[float(r), float(p), float(y)]))
        np.testing.assert_allclose(T[:3, :3], _rz(y) @ _ry(p) @ _rx(r), atol=1e-12)
