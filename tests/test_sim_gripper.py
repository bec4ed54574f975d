"""The simulated RG2: stroke, force limits, eq. 42 detection, a cube held through a lift."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pushgrasp.hal.sim import SimConfig, SimWorld  # noqa: E402
from pushgrasp.hal.sim.model import FINGERTIP_OFFSET  # noqa: E402
from pushgrasp.hal.sim.objects import ObjectSpec  # noqa: E402
from pushgrasp.kinematics import ik, trajectory  # noqa: E402


def _move_tip(world, x, y, z, duration=0.6):
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down, jaw along base x
    T[:3, 3] = [x, y, z + FINGERTIP_OFFSET]
    q0 = world.arm.joint_positions()
    world.arm.execute(trajectory.quintic(q0, ik.ik_nearest(T, q0), duration))


def test_stroke_is_0_to_110_mm_and_empty_close_is_not_a_grasp():
    w = SimWorld(SimConfig(), seed=0)
    w.gripper.open()
    assert w.gripper.width() == pytest.approx(0.110, abs=5e-4)
    w.gripper.open(0.06)
    assert w.gripper.width() == pytest.approx(0.06, abs=5e-4)
    assert w.gripper.close() == pytest.approx(0.0, abs=1e-3)
    assert not w.gripper.grasp_detected()
    with pytest.raises(ValueError, match="width"):
        w.gripper.open(0.2)


def test_grip_force_is_clipped_to_the_rg2_range():
    w = SimWorld(SimConfig(), seed=0)
    for asked, applied in ((100.0, 40.0), (1.0, 3.0), (20.0, 20.0)):
        w.gripper.open()
        w.gripper.close(asked)
        assert np.allclose(np.abs(w.model.actuator_forcerange[w.finger_act]), applied)


@pytest.mark.parametrize("force", [40.0, 10.0])
def test_cube_is_pinched_detected_and_lifted(force):
    w = SimWorld(SimConfig(), seed=0)
    w.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.05, 0.025))])
    w.gripper.open()
    _move_tip(w, -0.5, 0.05, 0.15)
    _move_tip(w, -0.5, 0.05, 0.02, 0.4)  # 3 cm below the top face
    width = w.gripper.close(force)
    assert width == pytest.approx(0.05, abs=2e-3)  # the cube's size, eq. 42 gap
    assert w.gripper.grasp_detected()
    # squeezing force on the pads is the commanded one
    assert np.allclose(np.abs(w.data.actuator_force[w.finger_act]), force, rtol=0.05)
    _move_tip(w, -0.5, 0.05, 0.25)
    cube = w.scene.object_poses()["object_0"]
    assert cube[2, 3] > 0.2  # lifted with the gripper
    assert w.gripper.grasp_detected()
    assert w.scene.remove_lifted() == 1
    assert w.scene.count_in_workspace() == 0
    # releasing does not drag anything along
    w.gripper.open()
    assert w.gripper.width() == pytest.approx(0.110, abs=5e-4)


def test_released_cube_does_not_stick_to_the_fingers():
    w = SimWorld(SimConfig(), seed=0)
    w.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))])
    w.gripper.open()
    _move_tip(w, -0.5, 0.0, 0.02)
    w.gripper.close()
    _move_tip(w, -0.5, 0.0, 0.10)
    w.gripper.open()
    w.scene.settle(2.0)
    cube = w.scene.object_poses()["object_0"]
    assert cube[2, 3] == pytest.approx(0.025, abs=2e-3)  # fell back onto the table
    _move_tip(w, -0.5, 0.0, 0.2)
    assert w.scene.object_poses()["object_0"][2, 3] == pytest.approx(0.025, abs=2e-3)


def _time_to_shut_after_the_object_vanishes(servo_lead):
    """Pinch a cube at 40 N, take it out of the hand, and return the seconds the jaw takes to
    close (gap under 1 mm) from there."""
    cfg = SimConfig()
    cfg.gripper.servo_lead = servo_lead
    w = SimWorld(cfg, seed=0)
    w.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))])
    w.gripper.open()
    _move_tip(w, -0.5, 0.0, 0.02)
    assert w.gripper.close(40.0) == pytest.approx(0.05, abs=2e-3)
    w.scene.remove("object_0")  # the pinched object slips out at once
    t0 = w.data.time
    while w.gripper.width() > 0.001:
        assert w.data.time - t0 < 1.0, "the jaw did not close"
        w.step_once()
    return w.data.time - t0


def test_a_finger_freed_by_a_slipping_object_closes_at_the_servo_speed():
    """The RG2 is speed-controlled: when a squeezed object slips out, the jaw closes at
    ``closing_speed`` once the fingers have taken up ``servo_lead``, instead of springing shut
    at the force limit (which flings squeezed-out objects across the table)."""
    g = SimConfig().gripper
    ramp_time = (0.049 - 2 * g.servo_lead) / g.closing_speed
    limited = _time_to_shut_after_the_object_vanishes(g.servo_lead)
    assert limited >= 0.9 * ramp_time
    assert _time_to_shut_after_the_object_vanishes(0.0) < 0.5 * limited  # springs shut


def test_servo_lead_too_small_for_the_force_is_refused():
    with pytest.raises(ValueError, match="servo_lead must be 0 .off. or at least 0.0096 m"):
        SimConfig(gripper={"servo_lead": 0.005})


def test_each_finger_servo_leads_its_own_finger_when_one_touches_first():
    """Off centre, one pad reaches the cube first and pushes it; the other keeps closing until
    it too is on the cube, each servo's target never more than ``servo_lead`` from its finger."""
    w = SimWorld(SimConfig(), seed=0)
    lead = w.cfg.gripper.servo_lead
    w.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))])
    w.gripper.open()
    _move_tip(w, -0.48, 0.0, 0.02)  # jaw along x, 2 cm off the cube's centre
    worst = []
    w.after_step = lambda: worst.append(
        float(np.abs(w.data.ctrl[w.finger_act] - w.data.qpos[w.finger_qpos]).max()))
    width = w.gripper.close(40.0)
    w.after_step = None
    assert width == pytest.approx(0.05, abs=2e-3)
    assert np.allclose(np.abs(w.data.actuator_force[w.finger_act]), 40.0, rtol=0.05)
    assert max(worst) <= lead + 1e-3
