"""Motion: Cartesian targets -> IK -> joint trajectory -> ``Arm.execute``.

Three kinds of motion, all checked before anything moves:

* :func:`move_joints`: a jerk-limited, time-optimal joint move (Ruckig, ``kinematics.plan_ruckig``)
  for free-space travel.
* :func:`move_to_pose`: the same, to the IK solution of a TCP pose nearest the current joints.
* :func:`move_linear`: a straight TCP line at constant orientation (descents, lifts, the push).
  The line is sampled every ``waypoint_spacing`` m, each sample solved with ``ik_nearest``
  seeded by the previous one, the joint path interpolated with a natural cubic spline in the path
  parameter ``s`` and timed by a rest-to-rest quintic ``s(t)`` (eqs 30-32) whose duration keeps the
  TCP under ``linear_velocity`` / ``linear_acceleration`` and every joint under
  ``joint_velocity``. So the TCP follows the line, to the spline's interpolation error
  (docs/PERFORMANCE_NOTES.md), with continuous acceleration.

Checks (``OutOfWorkspace``, raised before motion): a TCP target outside the workspace box (with a
margin), below the table plus a clearance or above the workspace ceiling; no IK solution inside the
joint limits; a jump between consecutive IK samples larger than ``max_joint_step`` (a singularity
on the line). The TCP offset ``cfg.tcp_offset`` maps the fingertip TCP to ``tool0``.

Only ``hal.interfaces.Arm`` is used, so this runs unchanged on the simulated and the real UR5.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import Arm, OutOfWorkspace
from pushgrasp.kinematics import dh, ik
from pushgrasp.kinematics.trajectory import JointLimits, plan_ruckig
from pushgrasp.workspace import Workspace

# A quintic rest-to-rest s(t) on [0, T] peaks at ds/dt = 1.875 / T and d2s/dt2 = 5.7735 / T^2.
_QUINTIC_PEAK_VEL = 1.875
_QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)


def as_config(cfg: PrimitiveConfig | Mapping | None) -> PrimitiveConfig:
    """Accept a ``PrimitiveConfig``, a mapping (e.g. an OmegaConf node) or None (defaults)."""
    if cfg is None:
        return PrimitiveConfig()
    if isinstance(cfg, PrimitiveConfig):
        return cfg
    if hasattr(cfg, "items"):
        known = {f.name for f in fields(PrimitiveConfig)}
        values = dict(cfg.items())
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown primitives key(s) {unknown}; known: {sorted(known)}")
        # A mapping's values are untyped; PrimitiveConfig.__post_init__ validates them.
        kwargs: dict[str, Any] = {
            k: list(v) if hasattr(v, "__iter__") and not isinstance(v, str) else v
            for k, v in values.items()}
        return PrimitiveConfig(**kwargs)
    raise TypeError(f"expected PrimitiveConfig or a mapping, got {type(cfg).__name__}")


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------


def _rotation_xyz(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return np.array([[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
                     [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
                     [-sy, cy * sx, cy * cx]])


def tcp_offset_matrix(cfg: PrimitiveConfig) -> np.ndarray:
    """``T_tool0_tcp`` (4x4) from ``cfg.tcp_offset``."""
    x, y, z, rx, ry, rz = (float(v) for v in cfg.tcp_offset)
    T = np.eye(4)
    T[:3, :3] = _rotation_xyz(rx, ry, rz)
    T[:3, 3] = (x, y, z)
    return T


def top_down_pose(x: float, y: float, z: float, jaw_angle: float) -> np.ndarray:
    """TCP pose pointing straight down at (x, y, z), jaw axis at ``jaw_angle`` about base z.

    TCP z = -base z (approach), TCP x = (cos a, sin a, 0) (jaw closing axis), y = z cross x.
    """
    c, s = math.cos(jaw_angle), math.sin(jaw_angle)
    T = np.eye(4)
    T[:3, 0] = (c, s, 0.0)
    T[:3, 2] = (0.0, 0.0, -1.0)
    T[:3, 1] = np.cross(T[:3, 2], T[:3, 0])
    T[:3, 3] = (x, y, z)
    return T


def tool0_from_tcp(T_base_tcp: np.ndarray, cfg: PrimitiveConfig) -> np.ndarray:
    """``T_base_tool0`` that puts the TCP at ``T_base_tcp``."""
    return np.asarray(T_base_tcp, dtype=np.float64) @ np.linalg.inv(tcp_offset_matrix(cfg))


def tcp_from_tool0(T_base_tool0: np.ndarray, cfg: PrimitiveConfig) -> np.ndarray:
    """TCP pose for a measured ``tool0`` pose (e.g. ``arm.tcp_pose()``)."""
    return np.asarray(T_base_tool0, dtype=np.float64) @ tcp_offset_matrix(cfg)


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------


@runtime_checkable
class ReportsJointLimits(Protocol):
    """An arm that reports its own joint limits (the simulated and the real UR5 do)."""

    @property
    def joint_limits(self) -> np.ndarray:
        """(6, 2) rad: lower and upper limit of each joint."""
        ...


def joint_limits_of(arm: Arm) -> np.ndarray:
    """The arm's joint limits if it reports them (``arm.joint_limits``), else the UR5's."""
    if not isinstance(arm, ReportsJointLimits):
        return np.asarray(dh.JOINT_LIMITS)
    limits = np.asarray(arm.joint_limits, dtype=np.float64)
    return np.stack([np.maximum(limits[:, 0], dh.JOINT_LIMITS[:, 0]),
                     np.minimum(limits[:, 1], dh.JOINT_LIMITS[:, 1])], axis=1)


def check_tcp_target(p: Sequence[float] | np.ndarray, workspace: Workspace, min_height: float,
                     what: str, margin: float = 0.0) -> None:
    """Raise ``OutOfWorkspace`` if TCP position ``p`` is outside the safe box."""
    x, y, z = (float(v) for v in p)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise OutOfWorkspace(f"{what}: target ({x}, {y}, {z}) is not finite")
    if not workspace.contains(x, y, margin=-margin):
        raise OutOfWorkspace(
            f"{what}: target x={x:.4f}, y={y:.4f} m lies outside the workspace x "
            f"[{workspace.x_min}, {workspace.x_max}], y [{workspace.y_min}, {workspace.y_max}]"
            f" (+{margin} m); pick a point inside it")
    z_low = workspace.z_table + min_height
    if z < z_low - 1e-9:
        raise OutOfWorkspace(f"{what}: fingertips at z={z:.4f} m would be below the table "
                             f"clearance {z_low:.4f} m (table {workspace.z_table} + {min_height})")
    z_high = workspace.z_table + workspace.z_max
    if z > z_high + 1e-9:
        raise OutOfWorkspace(f"{what}: target z={z:.4f} m is above the workspace ceiling "
                             f"{z_high:.4f} m (table + workspace.z_max)")


#: m: the elbow and the wrist joints stay this far above the table (about a UR5 link's radius)
ARM_TABLE_CLEARANCE = 0.05


def check_arm_above_table(q: np.ndarray, z_table: float, what: str) -> None:
    """Raise ``OutOfWorkspace`` if joints ``q`` put the elbow or a wrist joint (D-H frames 2-5)
    less than ``ARM_TABLE_CLEARANCE`` above the table: an IK branch with the upper arm pointing
    down reaches a TCP pose no TCP check objects to, through the table."""
    z = dh.fk_frames(q)[2:6, 2, 3]
    low = int(np.argmin(z))
    if z[low] < z_table + ARM_TABLE_CLEARANCE:
        joint = ("elbow", "wrist 1", "wrist 2", "wrist 3")[low]
        raise OutOfWorkspace(f"{what}: joints {np.round(q, 3).tolist()} put the {joint} at "
                             f"z={z[low]:.3f} m, less than {ARM_TABLE_CLEARANCE} m above the "
                             f"table ({z_table}); another IK branch or jaw angle is needed")


def solve_ik(T_base_tcp: np.ndarray, q_ref: np.ndarray, cfg: PrimitiveConfig,
             limits: np.ndarray, what: str) -> np.ndarray:
    """Joint angles for a TCP pose, nearest ``q_ref``; ``OutOfWorkspace`` if none exists."""
    try:
        return ik.ik_nearest(tool0_from_tcp(T_base_tcp, cfg), q_ref, limits=limits)
    except ik.UnreachableError as exc:
        p = np.asarray(T_base_tcp)[:3, 3]
        raise OutOfWorkspace(f"{what}: TCP pose at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is "
                             f"unreachable ({exc.reason}): {exc}") from exc


def check_joints(q: ArrayLike, limits: np.ndarray, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise OutOfWorkspace(f"{what}: joint target must be 6 finite angles, got {q!r}")
    bad = (q < limits[:, 0] - 1e-9) | (q > limits[:, 1] + 1e-9)
    if bad.any():
        j = int(np.argmax(bad))
        raise OutOfWorkspace(f"{what}: joint {j} target {q[j]:.4f} rad is outside its limits "
                             f"[{limits[j, 0]:.4f}, {limits[j, 1]:.4f}]")
    return q


# --------------------------------------------------------------------------------------------
# Trajectories
# --------------------------------------------------------------------------------------------


class _NaturalCubic:
    """Natural cubic spline through ``y`` (n, d) at uniform nodes on [0, 1], with derivatives."""

    def __init__(self, y: np.ndarray) -> None:
        y = np.asarray(y, dtype=np.float64)
        n = len(y)
        self.y = y
        self.h = 1.0 / (n - 1)
        M = np.zeros_like(y)  # second derivatives at the nodes
        if n > 2:
            A = np.zeros((n - 2, n - 2))
            idx = np.arange(n - 2)
            A[idx, idx] = 4.0
            A[idx[1:], idx[:-1]] = 1.0
            A[idx[:-1], idx[1:]] = 1.0
            rhs = 6.0 / self.h ** 2 * (y[2:] - 2 * y[1:-1] + y[:-2])
            M[1:-1] = np.linalg.solve(A, rhs)
        self.M = M

    def __call__(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(self.y)
        s = min(max(float(s), 0.0), 1.0)
        i = min(int(s / self.h), n - 2)
        h = self.h
        a = (i + 1) * h - s  # distance to the right node
        b = s - i * h  # distance from the left node
        y0, y1, m0, m1 = self.y[i], self.y[i + 1], self.M[i], self.M[i + 1]
        q = (m0 * a ** 3 + m1 * b ** 3) / (6 * h) + (y0 / h - m0 * h / 6) * a \
            + (y1 / h - m1 * h / 6) * b
        dq = (-m0 * a ** 2 + m1 * b ** 2) / (2 * h) - (y0 / h - m0 * h / 6) \
            + (y1 / h - m1 * h / 6)
        ddq = (m0 * a + m1 * b) / h
        return q, dq, ddq


@dataclass
class PathTrajectory:
    """A joint path ``q(s)`` (cubic spline) timed by a rest-to-rest quintic ``s(t)`` on [0, T].

    Satisfies ``hal.interfaces.JointTrajectory``. ``tcp_path`` keeps the Cartesian waypoints."""

    spline: _NaturalCubic
    total: float
    tcp_path: np.ndarray  # (n, 3) TCP waypoints

    @property
    def duration(self) -> float:
        return self.total

    def _s(self, t: float) -> tuple[float, float, float]:
        T = self.total
        u = min(max(t / T, 0.0), 1.0)
        s = u ** 3 * (10 - 15 * u + 6 * u * u)
        ds = 30 * u * u * (1 - u) ** 2 / T
        dds = 60 * u * (1 - u) * (1 - 2 * u) / (T * T)
        return s, ds, dds

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = self._s(t)
        q, dq, ddq = self.spline(s)
        return q, dq * ds, ddq * ds * ds + dq * dds

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.append(np.arange(0.0, self.total, dt), self.total)
        out = [self.at(float(x)) for x in t]
        q, dq, ddq = (np.array([o[k] for o in out]) for k in range(3))
        return t, q, dq, ddq


def linear_path(arm_q: np.ndarray, T_start: np.ndarray, p_end: np.ndarray,
                cfg: PrimitiveConfig, limits: np.ndarray, speed: float, what: str,
                q_start: np.ndarray | None = None) -> PathTrajectory:
    """Plan a straight TCP line from pose ``T_start`` to position ``p_end`` (same orientation).

    ``q_start``: joints at ``T_start`` (solved nearest ``arm_q`` if not given)."""
    p0 = np.asarray(T_start, dtype=np.float64)[:3, 3]
    p1 = np.asarray(p_end, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    n = max(2, int(math.ceil(length / cfg.waypoint_spacing)) + 1)
    q = np.empty((n, 6))
    q[0] = solve_ik(T_start, arm_q, cfg, limits, what) if q_start is None else q_start
    pts = p0 + np.linspace(0.0, 1.0, n)[:, None] * (p1 - p0)
    T = np.array(T_start, dtype=np.float64)
    for k in range(1, n):
        T[:3, 3] = pts[k]
        q[k] = solve_ik(T, q[k - 1], cfg, limits, what)
        step = float(np.abs(q[k] - q[k - 1]).max())
        if step > cfg.max_joint_step:
            raise OutOfWorkspace(f"{what}: the straight line passes near a singularity (a joint "
                                 f"jumps {step:.3f} rad between samples {cfg.waypoint_spacing} m "
                                 f"apart at ({pts[k][0]:.3f}, {pts[k][1]:.3f}, {pts[k][2]:.3f}))")
    spline = _NaturalCubic(q)
    # Duration: TCP speed and acceleration, and the fastest joint under its speed limit.
    T_v = _QUINTIC_PEAK_VEL * length / speed
    T_a = math.sqrt(_QUINTIC_PEAK_ACC * length / cfg.linear_acceleration)
    dq_ds = max(float(np.abs(spline(s)[1]).max()) for s in np.linspace(0, 1, 2 * n))
    T_j = _QUINTIC_PEAK_VEL * dq_ds / cfg.joint_velocity
    total = max(T_v, T_a, T_j, 0.02)
    return PathTrajectory(spline, total, pts)


def joint_move(q0: np.ndarray, q1: np.ndarray, cfg: PrimitiveConfig):
    """Jerk-limited, time-optimal joint move (Ruckig) under the config's joint limits."""
    lim = JointLimits(cfg.joint_velocity, cfg.joint_acceleration, cfg.joint_jerk)
    return plan_ruckig(q0, q1, lim)


# --------------------------------------------------------------------------------------------
# Public motions
# --------------------------------------------------------------------------------------------


def move_joints(arm: Arm, q: np.ndarray, cfg: PrimitiveConfig | Mapping | None = None) -> None:
    """Move to joint angles ``q`` with a jerk-limited joint trajectory (checked first)."""
    cfg = as_config(cfg)
    limits = joint_limits_of(arm)
    q1 = check_joints(q, limits, "move_joints")
    q0 = arm.joint_positions()
    if float(np.abs(q1 - q0).max()) < 1e-6:
        return
    arm.execute(joint_move(q0, q1, cfg))


def move_to_pose(arm: Arm, T_base_tcp: np.ndarray, cfg: PrimitiveConfig | Mapping | None = None,
                 workspace: Workspace | None = None, min_height: float = 0.0) -> np.ndarray:
    """Move the TCP to ``T_base_tcp`` (joint-space path to the nearest IK solution).

    With ``workspace`` the target position is checked against its box, table and ceiling.
    Returns the joint target."""
    cfg = as_config(cfg)
    T = np.asarray(T_base_tcp, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise OutOfWorkspace(f"move_to_pose: the target must be a finite 4x4 pose, got {T!r}")
    if workspace is not None:
        check_tcp_target(T[:3, 3], workspace, min_height, "move_to_pose")
    limits = joint_limits_of(arm)
    q0 = arm.joint_positions()
    q1 = solve_ik(T, q0, cfg, limits, "move_to_pose")
    if float(np.abs(q1 - q0).max()) > 1e-6:
        arm.execute(joint_move(q0, q1, cfg))
    return q1


def move_linear(arm: Arm, p_end: np.ndarray, cfg: PrimitiveConfig | Mapping | None = None,
                speed: float | None = None) -> None:
    """Move the TCP in a straight line from where it is to ``p_end``, keeping its orientation."""
    cfg = as_config(cfg)
    limits = joint_limits_of(arm)
    q0 = arm.joint_positions()
    T0 = tcp_from_tool0(dh.fk(q0), cfg)
    arm.execute(linear_path(q0, T0, p_end, cfg, limits, speed or cfg.linear_velocity,
                            "move_linear", q_start=q0))
