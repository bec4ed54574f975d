"""UR5 dynamics (eq. 29) against Pinocchio's RNEA and MuJoCo's mass matrix of the same URDF."""

from __future__ import annotations

import re
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from pushgrasp.kinematics import dh
from pushgrasp.kinematics.dynamics import UR5Dynamics, ur5_urdf_path


@pytest.fixture(scope="module")
def dyn() -> UR5Dynamics:
    return UR5Dynamics()


@pytest.fixture(scope="module")
def mj() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The same URDF loaded in MuJoCo (meshes dropped: only the inertial tags matter here)."""
    text = ur5_urdf_path().read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(r"<collision>.*?</collision>", "", text, flags=re.S)
    text = re.sub(
        r"(<robot[^>]*>)",
        r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>',
        text,
        count=1,
    )
    model = mujoco.MjModel.from_xml_string(text)
    return model, mujoco.MjData(model)


def _states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.uniform(dh.JOINT_LIMITS[:, 0], dh.JOINT_LIMITS[:, 1], (n, 6))
    qd = rng.uniform(-np.pi, np.pi, (n, 6))
    qdd = rng.uniform(-5, 5, (n, 6))
    return np.stack([q, qd, qdd], axis=1)


def test_urdf_is_found_in_the_installed_package() -> None:
    path = ur5_urdf_path()
    assert path.name == "ur5_robot.urdf" and path.is_file()
    assert "cmeel.prefix" in path.parts and "example-robot-data" in path.parts
    assert any(str(path).startswith(entry) for entry in sys.path if entry)


def test_mass_matrix_is_symmetric_positive_definite(dyn: UR5Dynamics) -> None:
    for q, _, _ in _states(300, 1):
        M = dyn.mass_matrix(q)
        assert M.shape == (6, 6)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 1e-4


def test_equation_29_terms_sum_to_pinocchio_rnea(dyn: UR5Dynamics) -> None:
    model = pin.buildModelFromUrdf(str(ur5_urdf_path()))
    data = model.createData()
    for q, qd, qdd in _states(300, 2):
        lhs = dyn.mass_matrix(q) @ qdd + dyn.coriolis(q, qd) @ qd + dyn.gravity(q)
        np.testing.assert_allclose(lhs, pin.rnea(model, data, q, qd, qdd), atol=1e-9)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd), lhs, atol=1e-9)
        np.testing.assert_allclose(
            dyn.gravity(q), pin.rnea(model, data, q, 0 * q, 0 * q), atol=1e-12
        )


def test_mass_matrix_and_bias_equal_mujoco(dyn: UR5Dynamics, mj) -> None:
    model, data = mj
    assert [model.joint(i).name for i in range(model.njnt)][0] == "shoulder_pan_joint"
    M_mj = np.zeros((6, 6))
    worst = 0.0
    for q, qd, _ in _states(200, 3):
        data.qpos[:] = q
        data.qvel[:] = qd
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, M_mj, data.qM) if hasattr(data, "qM") else mujoco.mj_fullM(
            model, data, M_mj
        )
        worst = max(worst, float(np.abs(M_mj - dyn.mass_matrix(q)).max()))
        # MuJoCo's bias force is C qd + G
        np.testing.assert_allclose(
            data.qfrc_bias, dyn.coriolis(q, qd) @ qd + dyn.gravity(q), atol=1e-6
        )
    assert worst < 1e-6


def test_mujoco_tool0_in_base_equals_fk(mj) -> None:
    """The URDF base (base_link turned by pi about z) is the frame of dh.fk in MuJoCo too."""
    model, data = mj
    b, t = model.body("base").id, model.body("tool0").id
    for q, _, _ in _states(50, 4):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        Rb, Rt = data.xmat[b].reshape(3, 3), data.xmat[t].reshape(3, 3)
        T = np.eye(4)
        T[:3, :3] = Rb.T @ Rt
        T[:3, 3] = Rb.T @ (data.xpos[t] - data.xpos[b])
        np.testing.assert_allclose(T, dh.fk(q), atol=1e-9)


def test_coriolis_matrix_satisfies_the_skew_symmetry_property(dyn: UR5Dynamics) -> None:
    """Mdot - 2 C is skew-symmetric (passivity), Mdot by central differences along qd."""
    h = 1e-6
    for q, qd, _ in _states(30, 5):
        Mdot = (dyn.mass_matrix(q + h * qd) - dyn.mass_matrix(q - h * qd)) / (2 * h)
        S = Mdot - 2 * dyn.coriolis(q, qd)
        np.testing.assert_allclose(S, -S.T, atol=1e-6)


@pytest.mark.parametrize(
    "fv, fc", [(0.0, 0.0), (0.7, 0.0), (0.0, 2.5), ([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], 1.5)]
)
def test_forward_of_inverse_is_identity_with_friction(fv, fc) -> None:
    dyn = UR5Dynamics(friction_viscous=fv, friction_coulomb=fc)
    plain = UR5Dynamics()
    for q, qd, qdd in _states(100, 6):
        tau = dyn.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), qdd, atol=1e-8)
        friction = np.asarray(fv) * qd + np.asarray(fc) * np.sign(qd)
        np.testing.assert_allclose(tau - plain.inverse_dynamics(q, qd, qdd), friction, atol=1e-9)
        # and forward dynamics solves M qdd = tau - (C qd + G + friction)
        rhs = tau - dyn.coriolis(q, qd) @ qd - dyn.gravity(q) - friction
        np.testing.assert_allclose(dyn.mass_matrix(q) @ qdd, rhs, atol=1e-8)


def test_gravity_at_home_pose_is_plausible(dyn: UR5Dynamics) -> None:
    """Arm stretched out horizontally: the shoulder carries the largest gravity torque."""
    G = dyn.gravity(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert abs(G[0]) < 1e-9
    assert abs(G[1]) > abs(G[2]) > abs(G[3]) > 0
    # upright arm: no gravity torque on the shoulder and elbow
    G_up = dyn.gravity(np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]))
    assert abs(G_up[1]) < 1e-6 and abs(G_up[2]) < 1e-6


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="friction_viscous"):
        UR5Dynamics(friction_viscous=-1.0)
    dyn = UR5Dynamics()
    with pytest.raises(ValueError, match="q must"):
        dyn.mass_matrix(np.zeros(5))
    with pytest.raises(ValueError, match="qd must"):
        dyn.coriolis(np.zeros(6), np.full(6, np.nan))
