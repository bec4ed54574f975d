"""Motion and the push / grasp primitives against fake Arm and Gripper devices.

The fakes record every trajectory; forward kinematics (``kinematics.dh``) is the oracle for where
the TCP went. No simulator: these are the planning rules that must hold on the real UR5 too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from pushgrasp.control import motion, primitives
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import Arm, Gripper, HardwareTimeout, OutOfWorkspace
from pushgrasp.kinematics import dh
from pushgrasp.workspace import Workspace

HOME = np.array([0.0, -2.379, 1.988, -1.18, -1.571, 1.571])


class FakeArm(Arm):
    def __init__(self, q=HOME, log=None, joint_limits=None, dt=0.002):
        self.q = np.array(q, dtype=float)
        self.log = [] if log is None else log
        self.trajectories = []
        self.samples = []  # per trajectory: (t, q, qd, qdd)
        self.guarded = []  # per trajectory: run with stop_on_contact
        self.dt = dt
        if joint_limits is not None:
            self.joint_limits = np.asarray(joint_limits, dtype=float)
        self._connected = True

    def connect(self):
        self._connected = True

    def disconnect(self):
        self._connected = False

    @property
    def is_connected(self):
        return self._connected

    def joint_positions(self):
        return self.q.copy()

    def joint_velocities(self):
        return np.zeros(6)

    def tcp_pose(self):
        return dh.fk(self.q)

    def execute(self, trajectory, stop_on_contact=False):
        self.guarded.append(stop_on_contact)
        T = float(trajectory.duration)
        t = np.append(np.arange(0.0, T, self.dt), T)
        out = [trajectory.at(float(x)) for x in t]
        q = np.array([o[0] for o in out])
        limits = getattr(self, "joint_limits", dh.JOINT_LIMITS)
        if np.any(q < limits[:, 0] - 1e-9) or np.any(q > limits[:, 1] + 1e-9):
            raise OutOfWorkspace("fake arm: joint limits")
        self.trajectories.append(trajectory)
        self.samples.append((t, q, np.array([o[1] for o in out]), np.array([o[2] for o in out])))
        self.log.append("execute")
        self.q = q[-1].copy()

    def stop(self):
        self.log.append("stop")


class FakeGripper(Gripper):
    """Closes to ``closed_width`` (the object's width, 0 for nothing between the fingers)."""

    def __init__(self, closed_width=0.0, log=None, width=0.11):
        self.closed_width = closed_width
        self.log = [] if log is None else log
        self._w = width
        self.forces = []

    def connect(self):
        pass

    def disconnect(self):
        pass

    @property
    def is_connected(self):
        return True

    def open(self, width=None):
        self._w = self.max_width if width is None else width
        self.log.append("open")

    def close(self, force=None):
        self._w = self.closed_width
        self.forces.append(force)
        self.log.append("close")
        return self._w

    def width(self):
        return self._w

    def grasp_detected(self):
        return self._w > 0.005


def tcp_positions(arm: FakeArm, offset: np.ndarray, k: int | None = None) -> np.ndarray:
    """(n, 3) TCP positions of recorded trajectory ``k`` (all if None), by forward kinematics."""
    qs = [s[1] for s in arm.samples] if k is None else [arm.samples[k][1]]
    q = np.concatenate(qs)
    return np.array([(dh.fk(qi) @ offset)[:3, 3] for qi in q])


WS = Workspace()
CFG = PrimitiveConfig()
OFFSET = motion.tcp_offset_matrix(CFG)


def _devices(closed_width=0.0, **arm_kw):
    log = []
    return FakeArm(log=log, **arm_kw), FakeGripper(closed_width, log=log), log


def _jaw_axis(q):
    return (dh.fk(q) @ OFFSET)[:3, 0]


# -- motion --------------------------------------------------------------------------------------


def test_straight_line_is_straight_timed_and_consistent():
    arm = FakeArm(dt=0.001)
    T0 = motion.top_down_pose(-0.45, 0.08, 0.16, 0.7)
    motion.move_to_pose(arm, T0, CFG, WS)
    assert np.allclose(dh.fk(arm.q) @ OFFSET, T0, atol=1e-9)  # the TCP offset maps tip -> tool0
    end = np.array([-0.45, 0.08, 0.03])
    motion.move_linear(arm, end, CFG)
    t, q, qd, qdd = arm.samples[-1]
    p = tcp_positions(arm, OFFSET, -1)
    d = (end - T0[:3, 3]) / np.linalg.norm(end - T0[:3, 3])
    off_line = np.linalg.norm((p - T0[:3, 3]) - np.outer((p - T0[:3, 3]) @ d, d), axis=1)
    assert off_line.max() < 1e-4  # within 0.1 mm of the line all the way
    assert np.allclose(p[0], T0[:3, 3], atol=1e-9) and np.allclose(p[-1], end, atol=1e-9)
    R = np.array([(dh.fk(qi) @ OFFSET)[:3, :3] for qi in q[::20]])
    assert np.abs(R - T0[:3, :3]).max() < 1e-6  # orientation held
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    assert speed.max() <= CFG.linear_velocity * 1.01
    assert np.abs(qd).max() <= CFG.joint_velocity
    # the reported derivatives are those of the path (finite differences agree)
    assert np.allclose(np.gradient(q, t, axis=0)[1:-1], qd[1:-1], atol=2e-3)
    assert np.allclose(np.gradient(qd, t, axis=0)[2:-2], qdd[2:-2], atol=0.2)
    assert np.abs(qd[[0, -1]]).max() < 1e-9 and np.abs(qdd[[0, -1]]).max() < 1e-9  # rest to rest


def test_motion_refuses_bad_targets_before_moving():
    arm = FakeArm()
    for T, msg in [(motion.top_down_pose(-0.9, 0.0, 0.1, 0.0), "outside the workspace"),
                   (motion.top_down_pose(-0.5, 0.0, -0.01, 0.0), "below the table"),
                   (motion.top_down_pose(-0.5, 0.0, 0.5, 0.0), "ceiling")]:
        with pytest.raises(OutOfWorkspace, match=msg):
            motion.move_to_pose(arm, T, CFG, WS)
    with pytest.raises(OutOfWorkspace, match="unreachable"):
        motion.move_to_pose(arm, motion.top_down_pose(-1.5, 0.0, 0.1, 0.0), CFG)
    with pytest.raises(OutOfWorkspace, match="outside its limits"):
        motion.move_joints(arm, [0, 0, 4.0, 0, 0, 0], CFG)
    assert arm.trajectories == []


def test_config_from_mapping_and_validation():
    yaml = OmegaConf.load("pushgrasp/conf/primitives/default.yaml")
    assert motion.as_config(yaml) == PrimitiveConfig()  # the yaml mirrors the dataclass
    with pytest.raises(ValueError, match="unknown primitives key"):
        motion.as_config({"push_lenght": 0.1})
    with pytest.raises(ValueError, match="primitives.push_length"):
        PrimitiveConfig(push_length=-0.1)
    with pytest.raises(ValueError, match="tcp_offset"):
        PrimitiveConfig(tcp_offset=[0, 0, 0.2])


# -- grasp ---------------------------------------------------------------------------------------


def test_grasp_descends_grasp_depth_below_the_surface_closes_lifts_and_goes_home():
    arm, gripper, log = _devices(closed_width=0.05)
    gripper._w = 0.0  # closed from a previous failure: must open first
    theta = math.radians(40)
    ok = primitives.grasp(arm, gripper, -0.52, 0.06, 0.05, theta, WS, CFG)
    assert ok is True
    assert log == ["open", "execute", "execute", "close", "execute", "execute"]
    assert gripper.forces == [CFG.grasp_force]
    # the descent (trajectory 1) and the lift (2) are vertical above the target
    descent, lift = tcp_positions(arm, OFFSET, 1), tcp_positions(arm, OFFSET, 2)
    for seg in (descent, lift):
        assert np.abs(seg[:, :2] - (-0.52, 0.06)).max() < 1e-4
    z_grasp = 0.05 - CFG.grasp_depth  # 3.6 cm (the paper: 3 cm) below the surface point
    assert descent[-1, 2] == pytest.approx(z_grasp, abs=1e-9)
    assert descent[0, 2] == pytest.approx(max(z_grasp + CFG.approach_height, CFG.travel_height))
    assert lift[-1, 2] == pytest.approx(z_grasp + CFG.lift_height, abs=1e-9)
    assert tcp_positions(arm, OFFSET)[:, 2].min() >= z_grasp - 1e-5  # never lower than the grasp
    # the jaw closes along +-theta (a parallel jaw is symmetric)
    jaw = _jaw_axis(arm.samples[1][1][-1])
    assert abs(abs(jaw @ (math.cos(theta), math.sin(theta), 0.0)) - 1) < 1e-9
    assert np.allclose(arm.q, CFG.home_joints)


def test_grasp_never_goes_below_the_table_clearance():
    arm, gripper, _ = _devices(closed_width=0.02)
    primitives.grasp(arm, gripper, -0.5, 0.0, 0.012, 0.0, WS, CFG)
    z = tcp_positions(arm, OFFSET)[:, 2]
    assert z.min() == pytest.approx(WS.z_table + CFG.grasp_min_height, abs=1e-9)


@pytest.mark.parametrize("closed, expected", [(0.0, False), (0.004, False), (0.006, True),
                                              (0.08, True)])
def test_grasp_success_is_the_finger_gap_threshold(closed, expected):
    arm, gripper, _ = _devices(closed_width=closed)
    assert primitives.grasp(arm, gripper, -0.5, 0.0, 0.05, 0.0, WS, CFG) is expected


def test_grasp_turns_the_wrist_least():
    # theta and theta + pi are the same grasp: wrist 3 never turns more than a quarter turn
    for r in range(36):
        theta = r * 2 * math.pi / 36
        arm, gripper, _ = _devices(closed_width=0.03)
        primitives.grasp(arm, gripper, -0.5, -0.1, 0.05, theta, WS, CFG)
        q_grasp = arm.samples[1][1][-1]
        assert abs(q_grasp[5] - HOME[5]) <= math.pi / 2 + 0.2, r
        jaw = _jaw_axis(q_grasp)
        assert abs(abs(jaw @ (math.cos(theta), math.sin(theta), 0.0)) - 1) < 1e-9


@pytest.mark.parametrize("x, y, z, msg", [
    (-0.20, 0.0, 0.05, "outside the workspace"),
    (-0.50, 0.3, 0.05, "outside the workspace"),
    (-0.50, 0.0, 0.40, "ceiling"),
    (float("nan"), 0.0, 0.05, "not finite"),
])
def test_refused_grasp_moves_nothing(x, y, z, msg):
    arm, gripper, log = _devices(closed_width=0.03)
    with pytest.raises(OutOfWorkspace, match=msg):
        primitives.grasp(arm, gripper, x, y, z, 0.3, WS, CFG)
    assert log == []


def test_joint_limits_are_checked_before_motion():
    tight = np.array(dh.JOINT_LIMITS, dtype=float)
    tight[5] = (1.0, 1.2)  # wrist 3 cannot reach either jaw orientation
    arm, gripper, log = _devices(closed_width=0.03, joint_limits=tight)
    with pytest.raises(OutOfWorkspace, match="joint"):
        primitives.grasp(arm, gripper, -0.5, 0.0, 0.05, 0.0, WS, CFG)
    assert log == []


# -- push ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("r", [0, 7, 18, 27, 33])
def test_push_is_a_closed_fingers_10cm_line_along_theta(r):
    theta = r * 2 * math.pi / 36
    arm, gripper, log = _devices()
    res = primitives.push(arm, gripper, -0.5, 0.0, 0.03, theta, WS, CFG)
    assert log[0] == "close" and log.count("execute") == 5 and "open" not in log
    stroke = tcp_positions(arm, OFFSET, 2)
    d = np.array([math.cos(theta), math.sin(theta)])
    assert np.allclose(stroke[0], (-0.5, 0.0, 0.03), atol=1e-9)
    assert np.allclose(stroke[-1, :2], np.array([-0.5, 0.0]) + 0.10 * d, atol=1e-9)
    assert np.abs(stroke[:, 2] - 0.03).max() < 1e-4
    rel = stroke[:, :2] - (-0.5, 0.0)
    assert np.abs(rel @ (-d[1], d[0])).max() < 1e-4  # straight
    assert np.all(np.diff(rel @ d) > -1e-9)  # forward only
    speed = np.linalg.norm(np.diff(stroke, axis=0), axis=1) / arm.dt
    assert speed.max() <= CFG.push_velocity * 1.01
    assert res.length == pytest.approx(0.10) and not res.clipped and res.theta == theta
    # the gripper's jaw may flip by pi (symmetric when closed), the push direction may not
    jaw = _jaw_axis(arm.samples[2][1][0])
    assert abs(abs(jaw[:2] @ d) - 1) < 1e-9
    retreat = tcp_positions(arm, OFFSET, 3)
    assert np.allclose(retreat[-1], (*res.end[:2], 0.03 + CFG.push_retreat_height), atol=1e-9)


def test_push_end_is_clipped_to_the_workspace_along_the_line():
    arm, gripper, _ = _devices()
    theta = math.radians(80)
    res = primitives.push(arm, gripper, -0.45, 0.18, 0.01, theta, WS, CFG)
    assert res.clipped and res.length < 0.10
    assert res.end[1] == pytest.approx(WS.y_max)
    direction = np.subtract(res.end[:2], res.start[:2])
    assert math.atan2(direction[1], direction[0]) == pytest.approx(theta)
    stroke = tcp_positions(arm, OFFSET, 2)
    assert all(WS.contains(x, y, margin=-1e-9) for x, y in stroke[:, :2])


def test_push_height_never_below_the_clearance():
    arm, gripper, _ = _devices()
    res = primitives.push(arm, gripper, -0.5, 0.0, -0.02, 0.0, WS, CFG)
    assert res.start[2] == pytest.approx(WS.z_table + CFG.push_min_height)
    assert tcp_positions(arm, OFFSET)[:, 2].min() >= WS.z_table + CFG.push_min_height - 1e-5


def test_refused_push_moves_nothing():
    arm, gripper, log = _devices()
    with pytest.raises(OutOfWorkspace, match="push start"):
        primitives.push(arm, gripper, -0.75, 0.0, 0.02, 0.0, WS, CFG)
    assert log == []


def test_primitives_take_the_yaml_config():
    cfg = OmegaConf.load("pushgrasp/conf/primitives/default.yaml")
    arm, gripper, _ = _devices(closed_width=0.04)
    assert primitives.grasp(arm, gripper, -0.5, 0.0, 0.05, 0.0, WS, cfg)
    primitives.push(arm, gripper, -0.5, 0.0, 0.02, 1.0, WS, cfg)


class BlockingArm(FakeArm):
    """Stalls (HardwareTimeout) on trajectory number ``block_at``, halfway along it."""

    def __init__(self, block_at, **kw):
        super().__init__(**kw)
        self.block_at = block_at
        self.calls = 0

    def execute(self, trajectory, stop_on_contact=False):
        self.calls += 1
        if self.calls == self.block_at:
            self.q = np.asarray(trajectory.at(0.5 * trajectory.duration)[0])
            self.log.append("blocked")
            raise HardwareTimeout("fake arm: stalled against an object")
        super().execute(trajectory)


def test_grasp_landing_on_an_object_backs_off_and_fails():
    log = []
    arm, gripper = BlockingArm(2, log=log), FakeGripper(0.05, log=log)
    assert primitives.grasp(arm, gripper, -0.5, 0.0, 0.05, 0.0, WS, CFG) is False
    assert log == ["execute", "blocked", "execute", "execute"]  # back off, home; never closes
    back_off = tcp_positions(arm, OFFSET, 1)
    assert np.abs(back_off[:, :2] - (-0.5, 0.0)).max() < 1e-4  # straight up
    assert back_off[-1, 2] == pytest.approx(CFG.travel_height)
    assert np.allclose(arm.q, CFG.home_joints)


def test_push_stroke_blocked_reports_the_distance_done():
    log = []
    arm, gripper = BlockingArm(3, log=log), FakeGripper(0.0, log=log)
    res = primitives.push(arm, gripper, -0.5, 0.0, 0.02, 0.0, WS, CFG)
    assert res.blocked and 0.02 < res.length < 0.08  # the quintic is halfway in time: ~half
    assert res.end[0] == pytest.approx(-0.5 + res.length) and res.end[1] == pytest.approx(0.0)
    assert log == ["close", "execute", "execute", "blocked", "execute", "execute"]
    assert tcp_positions(arm, OFFSET, 2)[-1, 2] == pytest.approx(0.02 + CFG.push_retreat_height)


def test_only_the_descents_are_guarded_moves():
    """The descents onto clutter ask the arm to stop on contact; travel, the push stroke (which
    must push), the lift and the way home do not."""
    arm, gripper = FakeArm(), FakeGripper(0.05)
    primitives.grasp(arm, gripper, -0.5, 0.0, 0.05, 0.3, WS, CFG)
    assert arm.guarded == [False, True, False, False]  # approach, descend, lift, home
    arm, gripper = FakeArm(), FakeGripper(0.0)
    primitives.push(arm, gripper, -0.5, 0.0, 0.02, 0.3, WS, CFG)
    assert arm.guarded == [False, True, False, False, False]  # approach, descend, stroke, up, home


def test_free_space_moves_never_dip_below_their_end_points():
    # joint-space travel (home -> above the target, back home) keeps the fingertips above the
    # lower of its two end points, so it cannot sweep through the clutter below
    rng = np.random.default_rng(0)
    for _ in range(30):
        x, y = rng.uniform(WS.x_min, WS.x_max), rng.uniform(WS.y_min, WS.y_max)
        arm, gripper, _ = _devices(closed_width=0.03)
        primitives.grasp(arm, gripper, x, y, 0.05, rng.uniform(-math.pi, math.pi), WS, CFG)
        for seg in (0, 3):
            z = tcp_positions(arm, OFFSET, seg)[:, 2]
            assert z.min() >= min(z[0], z[-1]) - 0.005


def test_no_grasp_or_push_reaches_through_the_table_with_its_elbow():
    """At the workspace's corner nearest the base, the IK solution nearest home for one of the
    two jaw angles of theta = 210 deg has the upper arm pointing down (elbow 0.1 m under the
    table, which the simulated arm ran into: "arm did not settle"). Every grasp and push over
    the near edge, at every rotation, now keeps the elbow and wrists above the table."""
    elbow_down = np.array([-2.28, -3.62, 2.01, 0.04, -1.57, 1.91])
    with pytest.raises(OutOfWorkspace, match="elbow at z=-0.1"):
        motion.check_arm_above_table(elbow_down, WS.z_table, "grasp")
    motion.check_arm_above_table(HOME, WS.z_table, "grasp")  # home is clear
    limits = motion.joint_limits_of(FakeArm())
    for x, y in ((-0.277, -0.155), (-0.277, 0.155), (-0.29, -0.21), (-0.29, 0.21)):
        for r in range(36):
            theta = r * 2 * math.pi / 36
            for plan in (primitives.plan_grasp(HOME, x, y, 0.0, theta, WS, CFG, limits),
                         primitives.plan_push(HOME, x, y, 0.0, theta, WS, CFG, limits)):
                for q in (plan.approach.q_end, plan.descend.q_end):
                    z = dh.fk_frames(q)[2:6, 2, 3]
                    assert z.min() >= WS.z_table + motion.ARM_TABLE_CLEARANCE, (x, y, r)
