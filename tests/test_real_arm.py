"""UR5Arm and RG2Gripper against the fake controller: motion, completion, faults, safety."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from pushgrasp.hal.interfaces import (
    ContactStop,
    HardwareError,
    HardwareTimeout,
    NotConnected,
    OutOfWorkspace,
    ProtectiveStop,
)
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.arm import UR5Arm
from pushgrasp.hal.real.config import GripperConfig, RealConfig, SafeBoxConfig, SafetyConfig
from pushgrasp.hal.real.fake_controller import FakeRG2, FakeURController
from pushgrasp.hal.real.gripper import RG2Gripper
from pushgrasp.hal.real.safety import SpeedLimitExceeded
from pushgrasp.kinematics import dh, ik
from pushgrasp.kinematics.trajectory import JointLimits, plan_ruckig, quintic

pytestmark = pytest.mark.usefixtures("no_leaked_threads")


def config_for(fake: FakeURController, **kw) -> RealConfig:
    return RealConfig(host="127.0.0.1", rtde_port=fake.rtde_port, script_port=fake.script_port,
                      rtde_frequency=500.0, **kw)


@pytest.fixture
def fake():
    with FakeURController(rg2=FakeRG2()) as f:
        yield f


@pytest.fixture
def arm(fake):
    a = UR5Arm(config_for(fake, settle_timeout=1.0))
    with a:
        yield a


def move(q0, dq, duration=0.6):
    return quintic(q0, q0 + np.asarray(dq, dtype=float), duration)


DQ = [0.3, -0.1, 0.2, 0.1, -0.1, 0.4]


# --------------------------------------------------------------------------------------------
# Motion
# --------------------------------------------------------------------------------------------


def test_state_readings_match_the_fake(arm, fake):
    np.testing.assert_allclose(arm.joint_positions(), fake.q, atol=1e-12)
    np.testing.assert_allclose(arm.tcp_pose(), dh.fk(fake.q), atol=1e-12)
    np.testing.assert_allclose(arm.joint_velocities(), 0.0)
    assert arm.is_connected


def test_execute_tracks_a_quintic_sample_by_sample(arm, fake):
    q0 = arm.joint_positions()
    traj = move(q0, DQ, 0.8)
    t_start = fake.timestamp
    arm.execute(traj)
    np.testing.assert_allclose(arm.joint_positions(), q0 + DQ, atol=1e-6)
    # the controller's trace follows the planned path (servoj at 125 Hz, linear in between)
    trace = fake.trace_since(t_start)
    moving = [(t, q) for t, q in trace if np.abs(q - q0).max() > 1e-9]
    t_first = moving[0][0] - 0.002
    errs = [np.abs(q - traj.at(t - t_first)[0]).max() for t, q in moving]
    assert max(errs) < 0.01  # within one servo interval of the plan
    assert moving[-1][0] - t_first == pytest.approx(0.8, abs=0.02)
    script = arm.connection.script.sent[-1]
    assert script.count("servoj(") == 100  # 0.8 s at 125 Hz


def test_execute_ruckig_and_movej_mode(fake):
    with UR5Arm(config_for(fake, execute_mode="movej")) as arm:
        q0 = arm.joint_positions()
        goal = q0 + np.array([-0.4, 0.1, 0.0, 0.0, 0.3, 0.0])
        arm.execute(plan_ruckig(q0, goal, JointLimits(1.0, 4.0, 40.0)))
        np.testing.assert_allclose(arm.joint_positions(), goal, atol=1e-6)
        assert "movej(" in arm.connection.script.sent[-1]
        assert "servoj(" not in arm.connection.script.sent[-1]


def _down_by(q0: np.ndarray, dz: float, duration: float):
    T = dh.fk(q0)
    T[2, 3] -= dz
    return quintic(q0, ik.ik_nearest(T, q0), duration)


def test_guarded_descent_stops_on_the_tcp_force_and_zeroes_the_estimate_first(fake):
    """A 5 cm descent onto a surface 2 cm below the flange: with ``stop_on_contact`` and a
    20 N threshold the arm is stopped (stopj) within a few mm past the surface and
    ``ContactStop`` raised; a 30 N offset in the estimate is zeroed first (a guarded motion in
    free space completes); without the guard the same descent runs to its end."""
    fake.force_bias = np.array([5.0, -4.0, 30.0])
    with UR5Arm(config_for(fake, contact_stop_force=20.0, settle_timeout=1.0)) as arm:
        q0 = arm.joint_positions()
        z0 = float(dh.fk(q0)[2, 3])
        arm.execute(_down_by(q0, 0.01, 0.5), stop_on_contact=True)  # free space: completes
        sent = arm.connection.script.sent[-1]
        assert sent.index("zero_ftsensor()") < sent.index("servoj(")
        fake.contact_surface_z = z0 - 0.02
        q1 = arm.joint_positions()
        with pytest.raises(ContactStop, match="20 N"):
            arm.execute(_down_by(q1, 0.04, 1.0), stop_on_contact=True)
        assert "stopj(" in arm.connection.script.sent[-1]
        z = float(dh.fk(arm.joint_positions())[2, 3])
        assert z0 - 0.026 < z < z0 - 0.02  # stopped just past the surface, 2 cm above the end
        assert np.abs(arm.joint_velocities()).max() <= arm.cfg.still_velocity
        arm.execute(_down_by(arm.joint_positions(), -0.01, 0.5))  # back up: unguarded, fine
        q2 = arm.joint_positions()
        arm.execute(_down_by(q2, 0.02, 0.5))  # unguarded descent past the surface runs on
        assert float(dh.fk(arm.joint_positions())[2, 3]) == pytest.approx(
            float(dh.fk(q2)[2, 3]) - 0.02, abs=1e-4)


def test_movej_and_stop(arm, fake):
    q0 = arm.joint_positions()
    arm.movej(q0 + [0.2, 0, 0, 0, 0, 0], v=1.0, a=2.0)
    np.testing.assert_allclose(arm.joint_positions()[0], q0[0] + 0.2, atol=1e-6)
    arm.stop()
    assert "stopj(" in arm.connection.script.sent[-1]


def test_movel_moves_the_flange_in_a_straight_line(arm, fake):
    T0 = arm.tcp_pose()
    T1 = T0.copy()
    T1[:3, 3] += [-0.05, 0.04, -0.03]
    t0 = fake.timestamp
    arm.movel(T1, v=0.2, a=1.0)
    np.testing.assert_allclose(arm.tcp_pose()[:3, 3], T1[:3, 3], atol=1e-5)
    pts = np.array([dh.fk(q)[:3, 3] for _, q in fake.trace_since(t0)])
    d = (T1[:3, 3] - T0[:3, 3]) / np.linalg.norm(T1[:3, 3] - T0[:3, 3])
    assert np.linalg.norm(np.cross(pts - T0[:3, 3], d), axis=1).max() < 1e-5
    assert "set_tcp(p[0, 0, 0, 0, 0, 0])" in arm.connection.script.sent[-1]


def test_speed_fraction_sets_the_slider_and_stretches_the_motion(fake):
    with UR5Arm(config_for(fake, speed_fraction=0.5)) as arm:
        time.sleep(0.05)
        assert arm.connection.state()["speed_scaling"] == pytest.approx(0.5)
        q0 = arm.joint_positions()
        t0 = fake.timestamp
        arm.execute(move(q0, DQ, 0.4))
        np.testing.assert_allclose(arm.joint_positions(), q0 + DQ, atol=1e-6)
        moving = [t for t, q in fake.trace_since(t0)
                  if np.abs(q - q0).max() > 1e-9 and np.abs(q - q0 - DQ).max() > 1e-9]
        assert moving[-1] - moving[0] == pytest.approx(0.8, abs=0.03)


def test_trajectory_must_start_at_the_arm(arm, fake):
    q0 = arm.joint_positions()
    n = len(fake.scripts)
    with pytest.raises(HardwareError, match="0.200 rad away.*joint 0"):
        arm.execute(move(q0 + [0.2, 0, 0, 0, 0, 0], DQ))
    assert len(fake.scripts) == n


def test_servo_rate_above_a_cb3_control_cycle_is_refused():
    with FakeURController(version=(3, 15, 7, 106331)) as cb3:
        arm = UR5Arm(config_for(cb3, servo_rate=500.0))
        with pytest.raises(HardwareError, match="servo_rate=500.0 Hz .* CB3"):
            arm.connect()
        assert not arm.is_connected
        with UR5Arm(config_for(cb3)) as ok:
            assert ok.is_connected


def test_a_misnamed_width_field_is_reported_by_name_at_connect(fake):
    cfg = config_for(fake, gripper=GripperConfig(width_field="tool_analog_input2"))
    with pytest.raises(rtde.UnknownField, match="tool_analog_input2") as e:
        RG2Gripper(cfg).connect()
    assert e.value.names == ["tool_analog_input2"]


def test_not_connected_is_a_clear_error(fake):
    arm = UR5Arm(config_for(fake))
    with pytest.raises(NotConnected, match="connect"):
        arm.joint_positions()


# --------------------------------------------------------------------------------------------
# Safety: refused before any byte leaves
# --------------------------------------------------------------------------------------------


def _refused(arm, fake, call, exc, match):
    sent = arm.connection.script.bytes_sent
    n = len(fake.scripts)
    with pytest.raises(exc, match=match):
        call()
    time.sleep(0.05)
    assert arm.connection.script.bytes_sent == sent and len(fake.scripts) == n


def test_target_outside_the_safe_box_is_refused_before_sending(fake):
    box = SafeBoxConfig(z_min=0.15)  # fingertips now too low at the start pose + a descent
    with UR5Arm(config_for(fake, safety=SafetyConfig(safe_box=box))) as arm:
        q0 = arm.joint_positions()
        T = dh.fk(q0)
        from pushgrasp.kinematics.ik import ik_nearest
        T[2, 3] -= 0.10  # 10 cm lower: fingertip at z ~ 0.11 < 0.15
        q_low = ik_nearest(T, q0)
        _refused(arm, fake, lambda: arm.execute(quintic(q0, q_low, 1.0)), OutOfWorkspace,
                 "tool point 1 .* outside the safe box \\(z must be in \\[0.150")
        _refused(arm, fake, lambda: arm.movej(q_low), OutOfWorkspace, "safe box")
        _refused(arm, fake, lambda: arm.movel(T), OutOfWorkspace, "movel sample .* safe box")


def test_joint_limits_and_speed_caps_are_refused_before_sending(arm, fake):
    q0 = arm.joint_positions()
    _refused(arm, fake, lambda: arm.execute(move(q0, [0, 0, 3.0, 0, 0, 0], 3.0)),
             OutOfWorkspace, "joint 2 = .* outside its limits")
    _refused(arm, fake, lambda: arm.execute(move(q0, [1.5, 0, 0, 0, 0, 0], 0.5)),
             SpeedLimitExceeded, "joint 0 speed .*max_joint_velocity")
    _refused(arm, fake, lambda: arm.movej(q0, v=5.0), SpeedLimitExceeded, "caps")


def test_tcp_speed_cap(fake):
    safety = SafetyConfig(max_tcp_velocity=0.2)
    with UR5Arm(config_for(fake, safety=safety)) as arm:
        q0 = arm.joint_positions()
        _refused(arm, fake, lambda: arm.execute(move(q0, [0.5, 0, 0, 0, 0, 0], 1.0)),
                 SpeedLimitExceeded, "tool point .* m/s, over robot.safety.max_tcp_velocity")


def test_dry_run_logs_the_script_and_sends_nothing(fake, caplog):
    with UR5Arm(config_for(fake, dry_run=True)) as arm:
        q0 = arm.joint_positions()
        with caplog.at_level(logging.INFO, logger="pushgrasp.hal.real.urscript"):
            arm.execute(move(q0, DQ))
        time.sleep(0.05)
        assert fake.scripts == []
        assert arm.connection.script.bytes_sent == 0
        assert "servoj(" in caplog.text and "dry run" in caplog.text
        np.testing.assert_allclose(arm.joint_positions(), q0)


# --------------------------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------------------------


def test_protective_stop_mid_motion_stops_the_sequence_and_nothing_more_is_sent(fake):
    cfg = config_for(fake)
    arm = UR5Arm(cfg)
    gripper = RG2Gripper(cfg, connection=arm.connection)
    with arm, gripper:
        q0 = arm.joint_positions()
        fake.fault_during_motion("protective_stop", after=0.2)
        with pytest.raises(ProtectiveStop, match="protective stop"):
            arm.execute(move(q0, DQ, 1.0))
        n = len(fake.scripts)
        sent = arm.connection.script.bytes_sent
        assert np.abs(fake.q - (q0 + DQ)).max() > 0.05  # stopped part way
        for call in (lambda: arm.execute(move(arm.joint_positions(), DQ)), gripper.close,
                     gripper.open, arm.stop, lambda: arm.movej(q0)):
            try:
                call()
            except ProtectiveStop as exc:
                assert "latched" in str(exc) or "cleared" in str(exc)
        time.sleep(0.1)
        assert len(fake.scripts) == n and arm.connection.script.bytes_sent == sent
        # clearing needs the robot cleared first
        with pytest.raises(ProtectiveStop, match="still stopped"):
            arm.clear_protective_stop()
        fake.clear_stop()
        time.sleep(0.05)
        arm.clear_protective_stop()
        assert arm.protective_stop is None
        q = arm.joint_positions()
        arm.execute(move(q, -np.asarray(DQ) * 0.5, 0.5))
        np.testing.assert_allclose(arm.joint_positions(), q - np.asarray(DQ) * 0.5, atol=1e-6)


@pytest.mark.parametrize("fault", ["emergency_stop"])
def test_emergency_stop_raises_protective_stop(fake, fault):
    with UR5Arm(config_for(fake)) as arm:
        fake.fault_during_motion(fault, after=0.1)
        with pytest.raises(ProtectiveStop, match="emergency stop"):
            arm.execute(move(arm.joint_positions(), DQ, 0.8))


def test_stop_before_sending_is_refused(fake, arm):
    fake.protective_stop()
    time.sleep(0.05)
    _refused(arm, fake, lambda: arm.execute(move(arm.joint_positions(), DQ)), ProtectiveStop,
             "protective stop")


def test_program_stopped_on_the_pendant_is_a_stop(fake, arm):
    q0 = arm.joint_positions()

    def stop_program():
        time.sleep(0.25)
        with fake._lock:
            fake._halt(rtde.RUNTIME_STOPPED)  # as the pendant's stop button

    th = threading.Thread(target=stop_program)
    th.start()
    with pytest.raises(ProtectiveStop, match="stopped before its end"):
        arm.execute(move(q0, DQ, 1.0))
    th.join()


def test_dropped_connection_mid_motion_raises_and_reconnect_works(fake, arm):
    q0 = arm.joint_positions()
    fake.fault_during_motion("drop", after=0.2)
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match="closed the connection|failed"):
        arm.execute(move(q0, DQ, 1.0))
    assert time.monotonic() - t0 < 1.5
    assert not arm.is_connected
    arm.connect()  # reconnect
    assert arm.is_connected
    time.sleep(1.0)  # the program kept running on the controller, as a real one would
    q = arm.joint_positions()
    np.testing.assert_allclose(q, q0 + DQ, atol=1e-6)
    arm.execute(move(q, -np.asarray(DQ), 0.6))
    np.testing.assert_allclose(arm.joint_positions(), q0, atol=1e-6)


def test_silent_controller_mid_motion_raises_timeout(fake, arm):
    fake.fault_during_motion("stall", after=0.1)
    t0 = time.monotonic()
    with pytest.raises(HardwareTimeout, match="no new state"):
        arm.execute(move(arm.joint_positions(), DQ, 1.0))
    assert time.monotonic() - t0 < 1.5
    fake.resume()


def test_garbage_mid_motion_raises_a_protocol_error(fake, arm):
    fake.fault_during_motion("garbage", after=0.1)
    with pytest.raises(HardwareError):
        arm.execute(move(arm.joint_positions(), DQ, 1.0))


def test_stuck_arm_times_out_and_stopj_is_sent(fake):
    with UR5Arm(config_for(fake, settle_timeout=0.3, start_timeout=0.3)) as arm:
        fake.fault_during_motion("stall_motion", after=0.1)
        t0 = time.monotonic()
        with pytest.raises(HardwareTimeout, match="did not complete.*stopj sent"):
            arm.execute(move(arm.joint_positions(), DQ, 0.5))
        assert time.monotonic() - t0 < 2.5
        deadline = time.monotonic() + 3.0
        while "stopj(" not in fake.scripts[-1]:
            assert time.monotonic() < deadline, "stopj never reached the controller"
            time.sleep(0.01)


def test_script_error_is_reported_with_the_controller_message(fake):
    with UR5Arm(config_for(fake, start_timeout=0.3)) as arm:
        with pytest.raises(HardwareTimeout, match="unknown function warp"):
            arm._run(["warp(9)"], arm.joint_positions(), 0.0, "test motion")


# --------------------------------------------------------------------------------------------
# Gripper
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["tool_io", "urcap"])
def test_gripper_closes_on_an_object_and_detects_it(fake, mode):
    cfg = config_for(fake, gripper=GripperConfig(mode=mode))
    with RG2Gripper(cfg) as g:
        assert g.width() == pytest.approx(0.110, abs=1e-3)
        fake.rg2.object_width = 0.045
        w = g.close(25.0)
        assert w == pytest.approx(0.045, abs=1e-3) and g.grasp_detected()
        g.open()
        assert g.width() == pytest.approx(0.110, abs=2.5e-3) and fake.rg2.width > 0.1
        fake.rg2.object_width = None
        w = g.close()
        assert w == pytest.approx(0.0, abs=1e-3) and not g.grasp_detected()
        if mode == "urcap":
            g.open(0.06)
            assert g.width() == pytest.approx(0.06, abs=1e-3)
            assert "rg_grip(60, 20)" in g.connection.script.sent[-1]
            assert fake.rg2.commands[-2] == ("width", 0.0)  # close sent width 0 ...
        else:
            assert "set_tool_digital_out(0, True)" in g.connection.script.sent[-1]


def test_gripper_width_mapping_from_volts(fake):
    cfg = config_for(fake)
    g = RG2Gripper(cfg)
    assert g.width_from_state({"tool_analog_input0": 0.0}) == 0.0
    assert g.width_from_state({"tool_analog_input0": 3.7}) == pytest.approx(0.110)
    assert g.width_from_state({"tool_analog_input0": 1.85}) == pytest.approx(0.055)
    assert g.width_from_state({"tool_analog_input0": 9.0}) == pytest.approx(0.110)  # clipped


def test_gripper_timeout_when_the_controller_stalls(fake):
    cfg = config_for(fake, gripper=GripperConfig(timeout=0.5))
    with RG2Gripper(cfg) as g:
        fake.stall(stream=False, motion=True)  # programs never progress
        with pytest.raises(HardwareTimeout, match="RG2"):
            g.close()
        fake.resume()
