"""The push and grasp primitives of the paper (sections 3.4.3 and 3.4.4), over ``hal`` devices.

``push(arm, gripper, x, y, z, theta, workspace, cfg)``: close the fingers, travel above the start
point, descend straight down to the push height, push ``push_length`` (0.10 m) in a straight line
along ``theta`` (the end point shortened along the line so it stays in the workspace), rise
straight up, go home.

``grasp(arm, gripper, x, y, z, theta, workspace, cfg) -> bool``: open the fingers, travel above
the point, descend straight down to ``grasp_depth`` (3.6 cm; the paper: 3) below the surface
point ``z`` (never lower than ``grasp_min_height`` above the table), close, lift straight up,
and report success by eq. 42: the finger gap after the lift is larger than
``grasp_success_width``. Then go home.
The gripper stays closed on the object; whoever removes the object opens it.

``theta`` is the jaw's closing direction (grasp) or the push direction (push), an angle about
base z. A parallel jaw is symmetric, so the gripper is turned to ``theta`` or ``theta + pi``,
whichever needs the smaller wrist-3 rotation from the current joints; for a push only the
gripper's orientation may flip, the push still goes along ``theta``.

Everything is planned before anything moves: each target is checked against the workspace box,
the table (with clearance) and the ceiling, every waypoint must have an IK solution inside the
joint limits, and only then do the gripper and arm move. A refused target raises
``OutOfWorkspace`` (nothing moved). Choices where the paper is silent: the push height is
``max(z, table + push_min_height)`` (the caller gives ``z``, VPG: the highest point under the
finger footprint plus a margin); the push end point is clipped along the push line rather than per
coordinate (VPG), so the push direction is always ``theta``.

The two descents are guarded moves (``Arm.execute(..., stop_on_contact=True)``): where the
device's contact threshold is on (simulation ``robot.arm.contact_stop_force``, real arm
``robot.contact_stop_force``; both 0, off, by default) a descent that meets an object stops there
and counts as blocked; with it off the arm presses on to a stall, as before. The push stroke is
never guarded (it must push).

Only ``hal.interfaces.Arm`` and ``Gripper`` are used: the same functions drive the simulation and
the real UR5 + RG2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from pushgrasp.control.config import PrimitiveConfig, grasp_full_opening, grasp_tip_height
from pushgrasp.control.motion import (
    PathTrajectory,
    as_config,
    check_arm_above_table,
    check_joints,
    check_tcp_target,
    joint_limits_of,
    joint_move,
    linear_path,
    solve_ik,
    tcp_from_tool0,
    top_down_pose,
)
from pushgrasp.hal.interfaces import (
    Arm,
    Gripper,
    HardwareTimeout,
    JointTrajectory,
    OutOfWorkspace,
)
from pushgrasp.kinematics import dh
from pushgrasp.workspace import Workspace

__all__ = ["PrimitiveConfig", "PushResult", "GraspPlan", "PushPlan", "push", "grasp",
           "plan_grasp", "plan_push", "clip_push_end"]


@dataclass(frozen=True)
class PushResult:
    """What a push did: base-frame start and end of the fingertips (m), the push direction and
    length actually used, whether the end was clipped to the workspace, the jaw angle used."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    theta: float
    length: float
    clipped: bool
    jaw_angle: float
    blocked: bool = False  # the descent or the stroke was stopped by an object (see module doc)


@dataclass
class _Segment:
    """One planned motion: a joint trajectory plus the joint angles it ends at."""

    trajectory: JointTrajectory | None  # None: nothing to move (a zero-length push)
    q_end: np.ndarray


@dataclass
class GraspPlan:
    """All motions of one grasp, checked; ``execute_grasp`` runs it."""

    jaw_angle: float
    grasp_point: np.ndarray
    approach_height: float  # z of the TCP above the grasp point (start of the descent)
    approach: _Segment
    descend: _Segment
    lift: _Segment


@dataclass
class PushPlan:
    """All motions of one push, checked; ``execute_push`` runs it."""

    result: PushResult
    approach: _Segment
    descend: _Segment
    push: _Segment
    retreat: _Segment


# --------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------


def clip_push_end(x: float, y: float, theta: float, length: float, workspace: Workspace
                  ) -> tuple[float, float, float]:
    """End (x, y) of a push of ``length`` along ``theta`` from (x, y), shortened along the line
    so it stays inside the workspace box; returns (x_end, y_end, length_used)."""
    c, s = math.cos(theta), math.sin(theta)
    t = length
    for p, d, lo, hi in ((x, c, workspace.x_min, workspace.x_max),
                         (y, s, workspace.y_min, workspace.y_max)):
        if d > 1e-12:
            t = min(t, (hi - p) / d)
        elif d < -1e-12:
            t = min(t, (lo - p) / d)
    t = max(t, 0.0)
    return x + t * c, y + t * s, t


def _jaw_candidates(theta: float) -> tuple[float, float]:
    return (theta, theta + math.pi)


def _segment_linear(q_start: np.ndarray, T_start: np.ndarray, p_end: np.ndarray,
                    cfg: PrimitiveConfig, limits: np.ndarray, speed: float, what: str
                    ) -> _Segment:
    traj: PathTrajectory = linear_path(q_start, T_start, p_end, cfg, limits, speed, what,
                                       q_start=q_start)
    q_end, _, _ = traj.at(traj.duration)
    return _Segment(traj, np.asarray(q_end))


def _segment_joint(q0: np.ndarray, q1: np.ndarray, cfg: PrimitiveConfig) -> _Segment:
    if float(np.abs(q1 - q0).max()) < 1e-6:
        return _Segment(None, q1)
    return _Segment(joint_move(q0, q1, cfg), np.asarray(q1))


def _approach_and_descend(q_now: np.ndarray, x: float, y: float, z_low: float, z_above: float,
                          jaw_angle_options: tuple[float, ...], cfg: PrimitiveConfig,
                          limits: np.ndarray, z_table: float, what: str
                          ) -> tuple[float, _Segment, _Segment]:
    """Plan travel above (x, y) and the straight descent, for the jaw angle that turns wrist 3
    least; an angle whose motion is infeasible, or whose arm would reach down through the table
    (``check_arm_above_table``), is skipped."""
    options = []
    errors = []
    for a in jaw_angle_options:
        T_above = top_down_pose(x, y, z_above, a)
        try:
            q_above = solve_ik(T_above, q_now, cfg, limits, what)
            check_arm_above_table(q_above, z_table, what)
        except OutOfWorkspace as exc:
            errors.append(str(exc))
            continue
        options.append((abs(q_above[5] - q_now[5]), float(np.abs(q_above - q_now).sum()), a,
                        T_above, q_above))
    options.sort(key=lambda o: (o[0], o[1]))
    for _, _, a, T_above, q_above in options:
        try:
            descend = _segment_linear(q_above, T_above, np.array([x, y, z_low]), cfg, limits,
                                      cfg.linear_velocity, what)
            check_arm_above_table(descend.q_end, z_table, what)
        except OutOfWorkspace as exc:
            errors.append(str(exc))
            continue
        return a, _segment_joint(q_now, q_above, cfg), descend
    raise OutOfWorkspace(errors[0] if errors else f"{what}: no feasible gripper orientation")


def _check_theta(theta: float) -> float:
    theta = float(theta)
    if not math.isfinite(theta):
        raise OutOfWorkspace(f"theta must be a finite angle in radians, got {theta}")
    return theta


# --------------------------------------------------------------------------------------------
# Planning (no motion)
# --------------------------------------------------------------------------------------------


def plan_grasp(q_now: np.ndarray, x: float, y: float, z: float, theta: float,
               workspace: Workspace, cfg: PrimitiveConfig, limits: np.ndarray) -> GraspPlan:
    """Check and plan a grasp from joints ``q_now``; raises ``OutOfWorkspace``."""
    theta = _check_theta(theta)
    table = workspace.z_table
    z_grasp = table + grasp_tip_height(cfg, float(z) - table)
    z_above = max(z_grasp + cfg.approach_height, table + cfg.travel_height)
    z_lift = z_grasp + cfg.lift_height
    p_grasp = np.array([x, y, z_grasp], dtype=np.float64)
    check_tcp_target(p_grasp, workspace, cfg.grasp_min_height, "grasp")
    check_tcp_target((x, y, z_above), workspace, cfg.grasp_min_height, "grasp approach")
    check_tcp_target((x, y, z_lift), workspace, cfg.grasp_min_height, "grasp lift")
    jaw, approach, descend = _approach_and_descend(q_now, x, y, z_grasp, z_above,
                                                   _jaw_candidates(theta), cfg, limits, table,
                                                   "grasp")
    T_grasp = top_down_pose(x, y, z_grasp, jaw)
    lift = _segment_linear(descend.q_end, T_grasp, np.array([x, y, z_lift]), cfg, limits,
                           cfg.linear_velocity, "grasp lift")
    return GraspPlan(jaw, p_grasp, z_above, approach, descend, lift)


def plan_push(q_now: np.ndarray, x: float, y: float, z: float, theta: float,
              workspace: Workspace, cfg: PrimitiveConfig, limits: np.ndarray) -> PushPlan:
    """Check and plan a push from joints ``q_now``; raises ``OutOfWorkspace``."""
    theta = _check_theta(theta)
    table = workspace.z_table
    z_push = max(float(z), table + cfg.push_min_height)
    check_tcp_target((x, y, z_push), workspace, cfg.push_min_height, "push start")
    x1, y1, length = clip_push_end(x, y, theta, cfg.push_length, workspace)
    z_above = max(z_push + cfg.approach_height, table + cfg.travel_height)
    z_retreat = z_push + cfg.push_retreat_height
    check_tcp_target((x, y, z_above), workspace, cfg.push_min_height, "push approach")
    check_tcp_target((x1, y1, z_retreat), workspace, cfg.push_min_height, "push retreat")
    jaws = tuple(a + cfg.push_jaw_angle for a in _jaw_candidates(theta))
    jaw, approach, descend = _approach_and_descend(q_now, x, y, z_push, z_above, jaws, cfg,
                                                   limits, table, "push")
    T_start = top_down_pose(x, y, z_push, jaw)
    p_end = np.array([x1, y1, z_push])
    if length > 1e-6:
        stroke = _segment_linear(descend.q_end, T_start, p_end, cfg, limits, cfg.push_velocity,
                                 "push")
    else:
        stroke = _Segment(None, descend.q_end)
    T_end = top_down_pose(x1, y1, z_push, jaw)
    retreat = _segment_linear(stroke.q_end, T_end, np.array([x1, y1, z_retreat]), cfg, limits,
                              cfg.linear_velocity, "push retreat")
    result = PushResult((float(x), float(y), z_push), (x1, y1, z_push), theta, length,
                        length < cfg.push_length - 1e-9, jaw)
    return PushPlan(result, approach, descend, stroke, retreat)


# --------------------------------------------------------------------------------------------
# Execution
# --------------------------------------------------------------------------------------------


def _run(arm: Arm, segment: _Segment, stop_on_contact: bool = False) -> None:
    if segment.trajectory is not None:
        arm.execute(segment.trajectory, stop_on_contact=stop_on_contact)


def _run_guarded(arm: Arm, segment: _Segment, cfg: PrimitiveConfig, limits: np.ndarray,
                 z_retreat: float, stop_on_contact: bool = False) -> bool:
    """Run a motion that an object may block (a descent onto clutter, a push stroke).

    If the arm cannot reach the end (``HardwareTimeout``: it stalled against something, or
    ``ContactStop`` where ``stop_on_contact`` asks the arm for a guarded move: the descents),
    back off straight up to ``z_retreat`` and return False; True if the motion completed."""
    try:
        _run(arm, segment, stop_on_contact)
        return True
    except HardwareTimeout:
        q = arm.joint_positions()
        T = tcp_from_tool0(dh.fk(q), cfg)
        p_up = np.array([T[0, 3], T[1, 3], max(z_retreat, T[2, 3])])
        arm.execute(linear_path(q, T, p_up, cfg, limits, cfg.linear_velocity, "back off",
                                q_start=q))
        return False


def _go_home(arm: Arm, cfg: PrimitiveConfig, limits: np.ndarray) -> None:
    if not cfg.return_home or cfg.home_joints is None:
        return
    home = check_joints(cfg.home_joints, limits, "home_joints")
    q = arm.joint_positions()
    if float(np.abs(home - q).max()) > 1e-4:
        arm.execute(joint_move(q, home, cfg))


def _open_for_grasp(gripper: Gripper, cfg: PrimitiveConfig) -> None:
    target = grasp_full_opening(cfg, gripper.max_width)
    if abs(gripper.width() - target) > 0.002:  # also narrows a gripper left wider (a drop)
        gripper.open(target)


def grasp(arm: Arm, gripper: Gripper, x: float, y: float, z: float, theta: float,
          workspace: Workspace, cfg: PrimitiveConfig | Mapping | None = None) -> bool:
    """Top-down parallel-jaw grasp at (x, y), surface height ``z``, jaw along ``theta``.

    Returns eq. 42's success: the finger gap after the lift exceeds ``grasp_success_width``.
    Raises ``OutOfWorkspace`` before any motion if the grasp cannot be made."""
    cfg = as_config(cfg)
    limits = joint_limits_of(arm)
    plan = plan_grasp(arm.joint_positions(), x, y, z, theta, workspace, cfg, limits)
    if cfg.home_joints is not None:
        check_joints(cfg.home_joints, limits, "home_joints")
    _open_for_grasp(gripper, cfg)
    _run(arm, plan.approach)
    z_above = float(plan.approach_height)
    if not _run_guarded(arm, plan.descend, cfg, limits, z_above, stop_on_contact=True):
        _go_home(arm, cfg, limits)  # the fingers landed on an object: a failed grasp
        return False
    try:
        gripper.close(cfg.grasp_force)
    except HardwareTimeout:
        pass  # the fingers did not come to rest (an object sliding between them): lift and see
    _run(arm, plan.lift)
    success = gripper.width() > cfg.grasp_success_width
    _go_home(arm, cfg, limits)
    return bool(success)


def push(arm: Arm, gripper: Gripper, x: float, y: float, z: float, theta: float,
         workspace: Workspace, cfg: PrimitiveConfig | Mapping | None = None) -> PushResult:
    """Straight push of the closed fingers from (x, y, z) along ``theta`` (section 3.4.3).

    Raises ``OutOfWorkspace`` before any motion if the push cannot be made."""
    cfg = as_config(cfg)
    limits = joint_limits_of(arm)
    plan = plan_push(arm.joint_positions(), x, y, z, theta, workspace, cfg, limits)
    if cfg.home_joints is not None:
        check_joints(cfg.home_joints, limits, "home_joints")
    if gripper.width() > 0.001:
        gripper.close(cfg.grasp_force)
    _run(arm, plan.approach)
    res = plan.result
    z_retreat = res.start[2] + cfg.push_retreat_height
    if not _run_guarded(arm, plan.descend, cfg, limits, z_retreat, stop_on_contact=True):
        result = replace(res, end=res.start, length=0.0, blocked=True)
    elif not _run_guarded(arm, plan.push, cfg, limits, z_retreat):
        T = tcp_from_tool0(dh.fk(arm.joint_positions()), cfg)
        d = np.array([math.cos(res.theta), math.sin(res.theta)])
        done = float(np.clip((T[:2, 3] - res.start[:2]) @ d, 0.0, res.length))
        end = (res.start[0] + done * d[0], res.start[1] + done * d[1], res.start[2])
        result = replace(res, end=end, length=done, blocked=True)
    else:
        _run(arm, plan.retreat)
        result = res
    _go_home(arm, cfg, limits)
    return result
