"""UR5 forward kinematics in the standard Denavit-Hartenberg form (paper section 3.2.2, eqs 1-4).

Each link transform is ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` and
``T_base_tool0 = A_1 A_2 ... A_6`` (eq. 2). The chain maps the UR controller's ``base`` frame
(= URDF ``base``) to ``tool0`` (= the flange frame of the controller's TCP with a zero offset),
with no extra transform at either end. The URDF ``base_link`` is ``base`` turned by pi about z;
:mod:`pushgrasp.kinematics.dynamics` accounts for that.

The D-H table used (UR convention, UR5 CB3, metres / radians)::

    i   a_i        alpha_i   d_i
    1   0          +pi/2     0.089159
    2   -0.425     0         0
    3   -0.39225   0         0
    4   0          +pi/2     0.10915
    5   0          -pi/2     0.09465
    6   0          0         0.0823

Where the paper differs, and why we follow the table above:

* Table 1 lists ``a2 = 0.425`` and ``a3 = 0.39225`` (positive) while the matrices of eq. 1 carry
  ``-0.425 c2`` and ``-0.39 c3``: with positive lengths the arm would point the wrong way at
  ``q = 0``. The negative values are the UR convention and match the robot (and the URDF).
* The third matrix of eq. 1 reads ``[s2 c2 0 -0.39 s3]`` in its second row; it must be
  ``[s3 c3 0 a3 s3]``.
* Table 1 gives ``d5 = 0.09456`` where eq. 1 gives ``0.09465``; the robot (and the URDF) has
  ``0.09465``. Table 1 also rounds ``d1`` to 0.0891 (eq. 1: 0.089); we use UR's 0.089159.
* The closed forms of eqs 3-4 carry further slips (``a_x = s1 c5 - c1 c234`` lacks the factor
  ``s5`` on its second term, ``n_x`` has ``+ c1 s234 s6`` for ``- c1 s234 s6``, ``p_y`` has
  ``a2 c2 c1`` for ``a2 c2 s1``). :func:`fk` is the exact product of eq. 2, written out by hand
  (joints 2-4 are parallel, so ``theta_2 + theta_3 + theta_4`` enters as one angle) and verified
  against Pinocchio's and MuJoCo's models of the URDF.

Joint limits (:data:`JOINT_LIMITS`): +-2 pi for every joint except the elbow, which is +-pi as in
example-robot-data's ``ur5_robot.urdf`` (beyond that the forearm hits the upper arm).
"""

from __future__ import annotations

import math

import numpy as np

#: Standard D-H parameters, one row per link: ``(a, alpha, d)``.
UR5_DH: np.ndarray = np.array(
    [
        [0.0, math.pi / 2, 0.089159],
        [-0.425, 0.0, 0.0],
        [-0.39225, 0.0, 0.0],
        [0.0, math.pi / 2, 0.10915],
        [0.0, -math.pi / 2, 0.09465],
        [0.0, 0.0, 0.0823],
    ],
    dtype=np.float64,
)
UR5_DH.setflags(write=False)

D1, D4, D5, D6 = 0.089159, 0.10915, 0.09465, 0.0823
A2, A3 = -0.425, -0.39225

#: Joint position limits in radians, shape (6, 2): ``[lower, upper]`` per joint.
JOINT_LIMITS: np.ndarray = np.array(
    [[-2 * math.pi, 2 * math.pi]] * 2 + [[-math.pi, math.pi]] + [[-2 * math.pi, 2 * math.pi]] * 3,
    dtype=np.float64,
)
JOINT_LIMITS.setflags(write=False)


def _check_q(q: object) -> tuple[float, float, float, float, float, float]:
    try:
        values = q.tolist() if isinstance(q, np.ndarray) else [float(v) for v in q]  # type: ignore[attr-defined,union-attr]
        q1, q2, q3, q4, q5, q6 = values
        total = q1 + q2 + q3 + q4 + q5 + q6  # NaN or inf in any entry makes it non-finite
    except (TypeError, ValueError) as exc:
        raise ValueError(f"q must be 6 joint angles in radians, got {q!r}") from exc
    if not isinstance(total, float | int) or not math.isfinite(total):
        raise ValueError(f"q must be 6 finite numbers, got {q!r}")
    return q1, q2, q3, q4, q5, q6


def fk(q: np.ndarray) -> np.ndarray:
    """Pose of ``tool0`` in ``base`` for joint angles ``q`` (6,), as a (4, 4) float64 array (eq. 2).

    Written out as scalar products (math module) so one call costs a few microseconds.
    """
    q1, q2, q3, q4, q5, q6 = _check_q(q)
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    s234, c234 = math.sin(q2 + q3 + q4), math.cos(q2 + q3 + q4)
    s5, c5 = math.sin(q5), math.cos(q5)
    s6, c6 = math.sin(q6), math.cos(q6)
    # Frame 6 in frame 1 (after A_1): R14 = Rz(q234) Rx(pi/2), R46 = A5 A6 rotation.
    c5c6, c5s6 = c5 * c6, c5 * s6
    m00 = c234 * c5c6 - s234 * s6
    m01 = -c234 * c5s6 - s234 * c6
    m02 = -c234 * s5
    m10 = s234 * c5c6 + c234 * s6
    m11 = -s234 * c5s6 + c234 * c6
    m12 = -s234 * s5
    m20, m21, m22 = s5 * c6, -s5 * s6, c5
    px = A2 * c2 + A3 * c23 - D6 * c234 * s5 + D5 * s234
    py = A2 * s2 + A3 * s23 - D6 * s234 * s5 - D5 * c234
    pz = D4 + D6 * c5
    # Premultiply by A_1 = Rz(q1) Tz(d1) Rx(pi/2): R01 = [[c1, 0, s1], [s1, 0, -c1], [0, 1, 0]].
    return np.array(
        [
            c1 * m00 + s1 * m20, c1 * m01 + s1 * m21, c1 * m02 + s1 * m22, c1 * px + s1 * pz,
            s1 * m00 - c1 * m20, s1 * m01 - c1 * m21, s1 * m02 - c1 * m22, s1 * px - c1 * pz,
            m10, m11, m12, D1 + py,
            0.0, 0.0, 0.0, 1.0,
        ]  # fmt: skip
    ).reshape(4, 4)


def link_transform(i: int, theta: float) -> np.ndarray:
    """D-H link transform ``A_i(theta) = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` of link ``i`` (0-5)."""
    a, alpha, d = UR5_DH[i]
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def fk_frames(q: np.ndarray) -> np.ndarray:
    """All seven frames of the chain in ``base``, shape (7, 4, 4).

    Frame 0 is ``base`` (identity), frame ``i`` is ``A_1 ... A_i``; frame 6 is ``tool0``.
    """
    qs = _check_q(q)
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i, theta in enumerate(qs):
        frames[i + 1] = frames[i] @ link_transform(i, theta)
    return frames


def fk_batch(q: np.ndarray) -> np.ndarray:
    """Vectorised :func:`fk` for ``q`` of shape (N, 6); returns (N, 4, 4)."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 6:
        raise ValueError(f"q must have shape (N, 6), got {q.shape}")
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s2, c2 = np.sin(q[:, 1]), np.cos(q[:, 1])
    q23 = q[:, 1] + q[:, 2]
    q234 = q23 + q[:, 3]
    s23, c23 = np.sin(q23), np.cos(q23)
    s234, c234 = np.sin(q234), np.cos(q234)
    s5, c5 = np.sin(q[:, 4]), np.cos(q[:, 4])
    s6, c6 = np.sin(q[:, 5]), np.cos(q[:, 5])
    m00 = c234 * c5 * c6 - s234 * s6
    m01 = -c234 * c5 * s6 - s234 * c6
    m02 = -c234 * s5
    m10 = s234 * c5 * c6 + c234 * s6
    m11 = -s234 * c5 * s6 + c234 * c6
    m12 = -s234 * s5
    m20, m21, m22 = s5 * c6, -s5 * s6, c5
    px = A2 * c2 + A3 * c23 - D6 * c234 * s5 + D5 * s234
    py = A2 * s2 + A3 * s23 - D6 * s234 * s5 - D5 * c234
    pz = D4 + D6 * c5
    T = np.zeros((q.shape[0], 4, 4))
    T[:, 0, 0] = c1 * m00 + s1 * m20
    T[:, 0, 1] = c1 * m01 + s1 * m21
    T[:, 0, 2] = c1 * m02 + s1 * m22
    T[:, 0, 3] = c1 * px + s1 * pz
    T[:, 1, 0] = s1 * m00 - c1 * m20
    T[:, 1, 1] = s1 * m01 - c1 * m21
    T[:, 1, 2] = s1 * m02 - c1 * m22
    T[:, 1, 3] = s1 * px - c1 * pz
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = m10, m11, m12, D1 + py
    T[:, 3, 3] = 1.0
    return T
