"""UR5 rigid-body dynamics (paper section 3.2.4, eqs 25-29) with Pinocchio.

The model is example-robot-data's ``ur5_robot.urdf``, found through the installed package
(:func:`ur5_urdf_path`). Equation 29 is

    M(q) qdd + C(q, qd) qd + G(q) + f_v qd + F_c sign(qd) = B tau_m

with ``B = I`` (joint torques are given directly; the motor-side transmission of the paper is not
modelled), and viscous ``f_v`` and Coulomb ``F_c`` friction per joint, default 0 (the URDF's
``damping``/``friction`` tags are zero as well). Gravity is 9.81 m/s^2 along -z of the URDF
``world``/``base_link``/``base`` frames (they share the z axis). ``sign(0) = 0``, so
:meth:`UR5Dynamics.forward_dynamics` at rest ignores Coulomb friction instead of modelling
stiction.

The URDF's ``base`` link is ``base_link`` turned by pi about z; :meth:`UR5Dynamics.tool0_pose`
returns the ``tool0`` pose expressed in ``base``, which is what :func:`pushgrasp.kinematics.dh.fk`
computes.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

_URDF_RELATIVE = Path("share", "example-robot-data", "robots", "ur_description", "urdf")


def ur5_urdf_path() -> Path:
    """Path of example-robot-data's ``ur5_robot.urdf`` in the installed package.

    The example-robot-data wheel installs its files under ``cmeel.prefix/share/example-robot-data``
    in site-packages (no Python module); every ``sys.path`` entry is searched for it.
    """
    for entry in sys.path:
        if entry and os.path.isdir(entry):
            path = Path(entry, "cmeel.prefix") / _URDF_RELATIVE / "ur5_robot.urdf"
            if path.is_file():
                return path
    raise FileNotFoundError(
        "example-robot-data's ur5_robot.urdf was not found on sys.path (looked for "
        "cmeel.prefix/share/example-robot-data); install it with `pip install example-robot-data`"
    )


def _per_joint(name: str, value: float | np.ndarray, nv: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (nv,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0 per joint, got {arr.tolist()}")
    return arr


class UR5Dynamics:
    """Equation 29 for the UR5: mass matrix, Coriolis matrix, gravity, inverse/forward dynamics.

    ``friction_viscous`` (N m s / rad) and ``friction_coulomb`` (N m) are scalars or 6-vectors.
    """

    def __init__(
        self,
        friction_viscous: float | np.ndarray = 0.0,
        friction_coulomb: float | np.ndarray = 0.0,
        urdf_path: str | os.PathLike | None = None,
    ) -> None:
        path = Path(urdf_path) if urdf_path is not None else ur5_urdf_path()
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.urdf_path = path
        nv = self.model.nv
        if nv != 6:
            raise ValueError(f"{path} has {nv} degrees of freedom; the UR5 model needs 6")
        self.friction_viscous = _per_joint("friction_viscous", friction_viscous, nv)
        self.friction_coulomb = _per_joint("friction_coulomb", friction_coulomb, nv)
        self._base_id = self.model.getFrameId("base")
        self._tool0_id = self.model.getFrameId("tool0")

    @staticmethod
    def _q(name: str, value: np.ndarray) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (6,) or not np.isfinite(arr).all():
            raise ValueError(f"{name} must be 6 finite numbers, got {value!r}")
        return arr

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), (6, 6), symmetric positive definite (CRBA)."""
        M = pin.crba(self.model, self.data, self._q("q", q))  # Pinocchio 4 fills both triangles
        return M.copy()

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal matrix C(q, qd), (6, 6), so that the term is ``C @ qd``."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._q("q", q), self._q("qd", qd))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques G(q), (6,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q("q", q)).copy()

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction torques ``f_v qd + F_c sign(qd)`` of eq. 29, (6,)."""
        qd = self._q("qd", qd)
        return self.friction_viscous * qd + self.friction_coulomb * np.sign(qd)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques of eq. 29: ``M qdd + C qd + G + f_v qd + F_c sign(qd)`` (RNEA)."""
        tau = pin.rnea(
            self.model, self.data, self._q("q", q), self._q("qd", qd), self._q("qdd", qdd)
        )
        return tau + self.friction(qd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations for torques ``tau`` (eq. 29 solved for qdd, ABA)."""
        qd = self._q("qd", qd)
        tau = self._q("tau", tau) - self.friction(qd)
        return pin.aba(self.model, self.data, self._q("q", q), qd, tau).copy()

    def tool0_pose(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's ``tool0`` pose in the URDF ``base`` frame, (4, 4) (oracle for ``dh.fk``)."""
        pin.framesForwardKinematics(self.model, self.data, self._q("q", q))
        oMb = self.data.oMf[self._base_id]
        oMt = self.data.oMf[self._tool0_id]
        return (oMb.actInv(oMt)).homogeneous
