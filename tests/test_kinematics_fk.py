"""Forward kinematics (eqs 1-4) against Pinocchio's model of example-robot-data's UR5 URDF."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushgrasp.kinematics import dh
from pushgrasp.kinematics.dynamics import UR5Dynamics


@pytest.fixture(scope="module")
def pinocchio_ur5() -> UR5Dynamics:
    return UR5Dynamics()


def _rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    # acos is ill-conditioned near 1: use the skew part for small angles
    w = Ra.T @ Rb
    s = 0.5 * np.linalg.norm([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
    return math.atan2(s, c)


def test_fk_matches_pinocchio_tool0_in_base(pinocchio_ur5: UR5Dynamics) -> None:
    rng = np.random.default_rng(20260101)
    lo, hi = dh.JOINT_LIMITS[:, 0], dh.JOINT_LIMITS[:, 1]
    worst_pos = worst_rot = 0.0
    for q in rng.uniform(lo, hi, size=(1000, 6)):
        T = dh.fk(q)
        ref = pinocchio_ur5.tool0_pose(q)
        worst_pos = max(worst_pos, float(np.abs(T[:3, 3] - ref[:3, 3]).max()))
        worst_rot = max(worst_rot, _rotation_angle(T[:3, :3], ref[:3, :3]))
    assert worst_pos < 1e-9
    assert worst_rot < 1e-9


def test_base_is_base_link_turned_by_pi(pinocchio_ur5: UR5Dynamics) -> None:
    """At q = 0 the UR5 stretches along -x of ``base`` (along +x of URDF ``base_link``)."""
    T = dh.fk(np.zeros(6))
    np.testing.assert_allclose(
        T[:3, 3], [-(0.425 + 0.39225), -(0.10915 + 0.0823), 0.089159 - 0.09465], atol=1e-12
    )
    model, data = pinocchio_ur5.model, pinocchio_ur5.data
    import pinocchio as pin

    pin.framesForwardKinematics(model, data, np.zeros(6))
    p_base_link = data.oMf[model.getFrameId("tool0")].translation
    assert p_base_link[0] == pytest.approx(0.425 + 0.39225, abs=1e-9)


def test_fk_is_the_product_of_the_dh_link_transforms() -> None:
    rng = np.random.default_rng(3)
    for q in rng.uniform(-math.pi, math.pi, size=(200, 6)):
        frames = dh.fk_frames(q)
        assert frames.shape == (7, 4, 4)
        np.testing.assert_array_equal(frames[0], np.eye(4))
        np.testing.assert_allclose(frames[6], dh.fk(q), atol=1e-14)
        # frame i is frame i-1 times A_i
        for i in range(6):
            np.testing.assert_allclose(
                frames[i + 1], frames[i] @ dh.link_transform(i, q[i]), atol=1e-14
            )


def test_fk_frames_joint_axes_are_pinocchio_joint_axes(pinocchio_ur5: UR5Dynamics) -> None:
    """D-H frame i-1's z axis is joint i's axis; its origin lies on that axis (Pinocchio)."""
    import pinocchio as pin

    model, data = pinocchio_ur5.model, pinocchio_ur5.data
    rng = np.random.default_rng(5)
    q = rng.uniform(-math.pi, math.pi, 6)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    oMb = data.oMf[model.getFrameId("base")]
    frames = dh.fk_frames(q)
    for j in range(6):
        J = pin.getJointJacobian(model, data, j + 1, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        axis = oMb.rotation.T @ J[3:, j]  # joint j's axis in base
        origin = oMb.actInv(data.oMi[j + 1]).translation
        z = frames[j][:3, 2]
        assert abs(abs(float(axis @ z)) - 1.0) < 1e-9
        offset = frames[j][:3, 3] - origin
        assert np.linalg.norm(offset - (offset @ z) * z) < 1e-9


def test_fk_batch_equals_fk() -> None:
    rng = np.random.default_rng(9)
    Q = rng.uniform(-2 * math.pi, 2 * math.pi, size=(300, 6))
    Tb = dh.fk_batch(Q)
    for q, T in zip(Q, Tb, strict=True):
        np.testing.assert_allclose(T, dh.fk(q), atol=1e-14)


@pytest.mark.parametrize("bad", [np.zeros(5), np.array([0, 0, 0, 0, 0, np.nan]), "abcdef", None])
def test_fk_rejects_bad_joint_vectors(bad: object) -> None:
    with pytest.raises(ValueError, match="q must"):
        dh.fk(bad)  # type: ignore[arg-type]


def test_dh_table_and_limits_are_read_only() -> None:
    assert dh.UR5_DH.shape == (6, 3)
    assert dh.JOINT_LIMITS.shape == (6, 2)
    with pytest.raises(ValueError):
        dh.UR5_DH[0, 0] = 1.0
    np.testing.assert_allclose(dh.UR5_DH[:, 2], [0.089159, 0, 0, 0.10915, 0.09465, 0.0823])
    np.testing.assert_allclose(dh.UR5_DH[:, 0], [0, -0.425, -0.39225, 0, 0, 0])
