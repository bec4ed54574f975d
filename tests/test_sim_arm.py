"""The simulated UR5: kinematics agree with the D-H model, trajectories are tracked to well under
a millimetre, joint limits refuse before moving, a blocked arm times out instead of hanging."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pushgrasp.hal.interfaces import (  # noqa: E402
    ContactStop,
    HardwareTimeout,
    JointTrajectory,
    MotionEvent,
    OutOfWorkspace,
)
from pushgrasp.hal.sim import SimConfig, SimWorld  # noqa: E402
from pushgrasp.hal.sim.config import ArmConfig  # noqa: E402
from pushgrasp.hal.sim.model import FINGERTIP_OFFSET  # noqa: E402
from pushgrasp.kinematics import dh, ik, trajectory  # noqa: E402


def _down(x: float, y: float, z_tip: float) -> np.ndarray:
    """tool0 pose putting the fingertips at (x, y, z_tip), pointing down, jaw along base x."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z_tip + FINGERTIP_OFFSET]
    return T


@pytest.fixture(scope="module")
def world() -> SimWorld:
    return SimWorld(SimConfig(), seed=0)


def test_tool0_pose_matches_the_dh_model(world):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, size=6)
        world.data.qpos[:6] = q
        world.state_edited()
        assert np.allclose(world.arm.tcp_pose(), dh.fk(q), atol=1e-9)
    world.reset_robot()
    assert np.allclose(world.arm.joint_positions(), world.cfg.arm.home_q)


def test_moderate_move_is_tracked_within_a_millimetre_at_the_tcp(world):
    world.reset_robot()
    q0 = world.arm.joint_positions()
    T = _down(-0.5, 0.1, 0.05)
    q1 = ik.ik_nearest(T, q0)
    world.arm.execute(trajectory.quintic(q0, q1, 1.0))
    report = world.arm.last_tracking
    assert report.max_tcp_error <= 1e-3
    assert report.max_joint_error <= 1e-3
    # it ends where the kinematics says (fingertip site and tool0)
    assert np.linalg.norm(world.arm.tcp_pose()[:3, 3] - T[:3, 3]) < 3e-4
    assert np.linalg.norm(world.arm.fingertip_position() - [-0.5, 0.1, 0.05]) < 3e-4
    assert np.abs(world.arm.joint_velocities()).max() <= world.cfg.arm.settle_velocity
    # and a jerk-limited Ruckig move back as well
    world.arm.execute(trajectory.plan_ruckig(q1, q0))
    assert world.arm.last_tracking.max_tcp_error <= 1e-3


def test_computed_torque_tracks_better_than_pd_with_gravity_compensation():
    """The measurement behind ArmConfig.controller."""
    errors = {}
    for controller in ("computed_torque", "pd_gravcomp"):
        cfg = SimConfig()
        cfg.arm.controller = controller
        w = SimWorld(cfg, seed=0)
        q0 = w.arm.joint_positions()
        q1 = ik.ik_nearest(_down(-0.45, -0.1, 0.1), q0)
        w.arm.execute(trajectory.quintic(q0, q1, 0.8))
        errors[controller] = w.arm.last_tracking.max_tcp_error
    assert errors["computed_torque"] < errors["pd_gravcomp"] / 5


def test_a_sample_outside_the_joint_limits_is_refused_before_moving(world):
    world.reset_robot()
    q0 = world.arm.joint_positions()
    q1 = q0.copy()
    q1[2] = 3.3  # elbow limit is +-pi
    with pytest.raises(OutOfWorkspace, match="elbow_joint"):
        world.arm.execute(trajectory.quintic(q0, q1, 1.0))
    assert np.array_equal(world.arm.joint_positions(), q0)


class _Straight(JointTrajectory):
    """A minimal trajectory (anything with duration and at(t) is accepted)."""

    def __init__(self, q0, q1, duration):
        self.q0, self.q1, self._duration = np.asarray(q0), np.asarray(q1), duration

    @property
    def duration(self) -> float:
        return self._duration

    def at(self, t):
        s = min(max(t / self._duration, 0.0), 1.0)
        blend = 3 * s**2 - 2 * s**3
        dblend = (6 * s - 6 * s**2) / self._duration
        ddblend = (6 - 12 * s) / self._duration**2
        dq = self.q1 - self.q0
        return self.q0 + blend * dq, dblend * dq, ddblend * dq


def test_any_duration_and_at_trajectory_is_accepted(world):
    world.reset_robot()
    q0 = world.arm.joint_positions()
    q1 = q0 + np.array([0.2, -0.1, 0.1, 0.1, 0.0, -0.3])
    world.arm.execute(_Straight(q0, q1, 0.7))
    assert np.abs(world.arm.joint_positions() - q1).max() <= world.cfg.arm.settle_tolerance


def test_blocked_arm_raises_timeout_instead_of_hanging():
    w = SimWorld(SimConfig(), seed=0)
    q0 = w.arm.joint_positions()
    q1 = ik.ik_nearest(_down(-0.5, 0.0, -0.06), q0)  # fingertips 6 cm into the table
    with pytest.raises(HardwareTimeout, match="did not settle"):
        w.arm.execute(trajectory.quintic(q0, q1, 1.0))
    assert w.scene.check_fault() is None


def test_arm_resting_under_a_light_load_is_accepted_at_the_timeout():
    """A steady 10 N push on the wrist holds the arm at rest ~0.5 mrad off its target, beyond
    ``settle_tolerance`` (0.2 mrad) but within ``settle_rest_tolerance``: the motion completes
    (it used to raise "did not settle"); with the rest tolerance at ``settle_tolerance`` the old
    timeout comes back, and a truly blocked arm (the table test above) still raises."""
    for rest, completes in ((0.001, True), (0.0002, False)):
        cfg = SimConfig()
        cfg.arm.settle_rest_tolerance = rest
        w = SimWorld(cfg, seed=0)
        w.data.xfrc_applied[w.model.body("wrist_3_link").id, :3] = [10.0, 10.0, 0.0]
        q0 = w.arm.joint_positions()
        traj = trajectory.quintic(q0, q0 + np.array([0.1, -0.05, 0.05, 0.0, 0.0, 0.2]), 0.5)
        if completes:
            w.arm.execute(traj)
            report = w.arm.last_tracking
            assert cfg.arm.settle_tolerance < report.final_joint_error <= rest
            assert report.settle_time >= cfg.arm.settle_timeout  # it waited the whole timeout
            assert np.abs(w.arm.joint_velocities()).max() <= cfg.arm.settle_velocity
        else:
            with pytest.raises(HardwareTimeout, match="did not settle"):
                w.arm.execute(traj)


def test_settle_rest_tolerance_below_settle_tolerance_is_refused():
    with pytest.raises(ValueError, match="settle_rest_tolerance"):
        SimConfig(arm=ArmConfig(settle_rest_tolerance=0.0001))


def test_guarded_descent_stops_at_the_contact_force_and_holds_there():
    """A descent 6 cm into the table: with ``stop_on_contact`` and a 20 N threshold the arm
    stops on touching the table and holds there, pressing about the threshold instead of the
    joint torque limits; without the guard (or with threshold 0) it presses on to a stall."""
    cfg = SimConfig()
    cfg.arm.contact_stop_force = 20.0
    w = SimWorld(cfg, seed=0)
    q0 = w.arm.joint_positions()
    q1 = ik.ik_nearest(_down(-0.5, 0.0, -0.06), q0)
    traj = trajectory.quintic(q0, q1, 1.0)
    with pytest.raises(ContactStop, match="20 N"):
        w.arm.execute(traj, stop_on_contact=True)
    assert np.abs(w.arm.joint_velocities()).max() <= cfg.arm.settle_velocity  # at rest
    assert w.arm.last_tracking.settle_time < 0.5
    tip_z = w.tcp_points(w.arm.joint_positions()[None])[0, 2]
    assert -0.004 < tip_z < 0.01  # on the table, not 6 cm into it
    w.step(50)
    assert w.gripper_contact_force() < 3 * cfg.arm.contact_stop_force
    assert w.scene.check_fault() is None

    plain = SimWorld(cfg, seed=0)  # an ordinary motion is not guarded
    with pytest.raises(HardwareTimeout, match="did not settle"):
        plain.arm.execute(traj)
    assert plain.gripper_contact_force() > 10 * cfg.arm.contact_stop_force
    off = SimWorld(SimConfig(), seed=0)  # threshold 0: the guard is off
    with pytest.raises(HardwareTimeout, match="did not settle"):
        off.arm.execute(traj, stop_on_contact=True)


def test_guarded_motion_in_free_space_completes(world):
    world.reset_robot()
    world.cfg.arm.contact_stop_force = 5.0
    try:
        q0 = world.arm.joint_positions()
        q1 = q0 + np.array([0.1, -0.05, 0.05, 0.0, 0.0, 0.2])
        world.arm.execute(trajectory.quintic(q0, q1, 0.5), stop_on_contact=True)
    finally:
        world.cfg.arm.contact_stop_force = 0.0
    assert np.abs(world.arm.joint_positions() - q1).max() <= world.cfg.arm.settle_tolerance


def test_stop_holds_the_current_position(world):
    world.reset_robot()
    q = world.arm.joint_positions()
    world.arm.stop()
    world.step(100)
    assert np.abs(world.arm.joint_positions() - q).max() < 1e-5


def test_spec_hook_attaches_to_the_gripper_before_compiling():
    import mujoco

    from pushgrasp.hal.sim.model import GRIPPER_BODY, TOOL0_BODY

    def hook(spec):
        assert spec.body(TOOL0_BODY) is not None
        plate = spec.body(GRIPPER_BODY).add_body()
        plate.name = "test_plate"
        plate.pos = [0.0, 0.05, 0.1]
        geom = plate.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [0.02, 0.02, 0.002]
        geom.contype = geom.conaffinity = 0

    w = SimWorld(SimConfig(), seed=0, spec_hook=hook)
    w.scene.place([])  # survives scene rebuilds
    w.sync()
    T = w.arm.tcp_pose()
    plate = w.model.body("test_plate").id
    assert np.allclose(w.data.xpos[plate], T[:3, :3] @ [0.0, 0.05, 0.1] + T[:3, 3], atol=1e-9)


def test_a_joint_torque_command_bypasses_the_controller_until_a_target_is_set(world):
    """``set_arm_torque``: the torques are applied as given (zero torque: the arm sags under
    gravity; the controller's own torque at rest: it stays); ``set_arm_target`` takes over."""
    world.reset_robot()
    q0 = world.arm.joint_positions()
    world.set_arm_torque(np.zeros(6))
    world.step(100)
    assert np.abs(world.arm.joint_positions() - q0).max() > 0.01
    world.reset_robot()
    world.step(1)
    hold = world.data.ctrl[:6].copy()  # what the controller applies to hold home at rest
    world.set_arm_torque(hold)
    world.step(100)
    assert np.abs(world.arm.joint_positions() - q0).max() < 1e-3
    world.set_arm_target(q0, np.zeros(6), np.zeros(6))
    world.step(1000)
    assert np.abs(world.arm.joint_positions() - q0).max() < 1e-4
    q_d, qd_d, qdd_d = world.arm_target
    assert np.array_equal(q_d, q0) and not qd_d.any() and not qdd_d.any()
    with pytest.raises(ValueError, match="arm torque must be 6 finite numbers"):
        world.set_arm_torque([1.0, 2.0])


def test_every_device_command_ends_with_a_motion_event(world):
    """The motion listeners hear each arm motion and gripper command as it ends, with the
    error it raised (a refused trajectory), in order; the RG2's width is the physics' own."""
    world.reset_robot()
    heard: list[MotionEvent] = []
    world.motion_listeners.append(heard.append)
    try:
        q0 = world.arm.joint_positions()
        q1 = q0.copy()
        q1[0] += 0.2
        world.arm.execute(trajectory.quintic(q0, q1, 0.5))
        bad = q1.copy()
        bad[2] = 3.3
        with pytest.raises(OutOfWorkspace):
            world.arm.execute(trajectory.quintic(q1, bad, 0.5))
        world.gripper.close()
        assert world.gripper.width() == world.finger_width < 0.002
        world.gripper.open()
    finally:
        world.motion_listeners.remove(heard.append)
    assert [(e.device, e.command, type(e.error).__name__) for e in heard] == [
        ("arm", "execute", "NoneType"), ("arm", "execute", "OutOfWorkspace"),
        ("gripper", "close", "NoneType"), ("gripper", "open", "NoneType")]
