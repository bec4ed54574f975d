"""SafetyGuard: limits checked before sending, and the protective-stop latch."""

from __future__ import annotations

import time

import numpy as np
import pytest

from pushgrasp.hal.interfaces import OutOfWorkspace, ProtectiveStop
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.config import SafeBoxConfig, SafetyConfig
from pushgrasp.hal.real.safety import SafetyGuard, SpeedLimitExceeded, state_int, stop_reason
from pushgrasp.kinematics import dh

Q0 = np.array([0.0, -1.9, 1.9, -1.571, -1.571, 0.0])


def guard(**kw) -> SafetyGuard:
    return SafetyGuard(SafetyConfig(**kw), dh.JOINT_LIMITS, dh.fk)


def state(**values) -> rtde.State:
    base = {"robot_mode": 7, "safety_mode": 1, "runtime_state": 1}
    base.update(values)
    return rtde.State(base, 0.0, time.monotonic(), 1)


def test_tool_points_follow_forward_kinematics():
    g = guard()
    T = dh.fk(Q0)
    pts = g.tool_points_in_base(Q0)
    np.testing.assert_allclose(pts[0], T[:3, 3])
    np.testing.assert_allclose(pts[1], T[:3, 3] + 0.20 * T[:3, 2])  # 20 cm along tool z


def test_safe_box_names_the_axis_and_bound():
    g = guard(safe_box=SafeBoxConfig(x_min=-0.8, x_max=-0.2, y_min=-0.3, y_max=0.3,
                                     z_min=0.0, z_max=0.5))
    g.check_points(np.array([[-0.5, 0.0, 0.1]]))
    for p, axis in (([-0.9, 0, 0.1], "x"), ([-0.5, 0.31, 0.1], "y"), ([-0.5, 0, -0.001], "z")):
        with pytest.raises(OutOfWorkspace, match=f"{axis} must be in"):
            g.check_points(np.array([p]))
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    T[:3, 3] = [-0.5, 0.0, 0.15]  # fingertips at z = -0.05
    with pytest.raises(OutOfWorkspace, match="tool point 1"):
        g.check_pose(T)


def test_joint_limits_and_non_finite_values():
    g = guard()
    g.check_joints(Q0)
    q = Q0.copy()
    q[2] = 3.5
    with pytest.raises(OutOfWorkspace, match="joint 2 = 3.5000 rad is outside"):
        g.check_joints(q)
    q[2] = np.nan
    with pytest.raises(OutOfWorkspace, match="non-finite"):
        g.check_joints(q)


def test_speed_and_acceleration_caps():
    g = guard(max_joint_velocity=1.0, max_joint_acceleration=2.0, max_tcp_velocity=10.0)
    t = np.linspace(0, 1, 11)
    q = np.tile(Q0, (11, 1))
    q[:, 0] += 0.5 * t
    g.check_samples(t, q)  # 0.5 rad/s, estimated from the samples
    q[:, 0] = Q0[0] + 1.5 * t
    with pytest.raises(SpeedLimitExceeded, match="joint 0 speed 1.500"):
        g.check_samples(t, q)
    qdd = np.zeros((11, 6))
    qdd[4, 3] = -2.5
    with pytest.raises(SpeedLimitExceeded, match="joint 3 acceleration 2.500"):
        g.check_samples(t, np.tile(Q0, (11, 1)), np.zeros((11, 6)), qdd)
    assert issubclass(SpeedLimitExceeded, OutOfWorkspace)


@pytest.mark.parametrize("values, words", [
    ({"safety_mode": 3}, "protective stop"),
    ({"safety_mode": 7}, "robot emergency stop"),
    ({"safety_mode": 6}, "system emergency stop"),
    ({"safety_mode": 5}, "safeguard stop"),
    ({"safety_mode": 9}, "fault"),
    ({"robot_mode": 5}, "idle, not running"),
    ({"runtime_state": 4}, "paused"),
    ({"runtime_state": 3}, "pausing"),
])
def test_stop_states_latch_until_cleared(values, words):
    g = guard()
    assert stop_reason(state()) is None
    assert stop_reason(state(safety_mode=2)) is None  # reduced mode may move
    assert stop_reason(state(runtime_state=2)) is None
    with pytest.raises(ProtectiveStop, match=words):
        g.check_state(state(**values))
    assert g.stopped is not None
    with pytest.raises(ProtectiveStop, match="latched"):
        g.require_clear()
    with pytest.raises(ProtectiveStop, match="still stopped"):
        g.clear(state(**values))
    g.clear(state())
    g.require_clear()
    assert g.stopped is None


def test_integer_fields_are_read_as_ints_and_a_non_number_is_named():
    st = state(robot_mode=np.int32(7), output_int_register_24=-3)
    assert state_int(st, "robot_mode") == 7 and type(state_int(st, "robot_mode")) is int
    assert state_int(st, "output_int_register_24") == -3
    assert stop_reason(st) is None
    with pytest.raises(TypeError, match="'safety_mode' is 'normal', not an integer"):
        stop_reason(state(safety_mode="normal"))
    with pytest.raises(KeyError, match="not in the output recipe"):
        state_int(st, "actual_q")
