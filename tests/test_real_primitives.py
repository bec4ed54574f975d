"""The simulation's own ``control.grasp`` and ``control.push`` drive UR5Arm + RG2Gripper against
the fake UR controller, and the fake arm goes through the poses the primitives promise.

The oracle is geometry, not the planner: the fingertip point (tool0 + ``tcp_offset``) computed
with D-H forward kinematics from the joint trace the fake controller recorded.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest

from pushgrasp.control import primitives
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import OutOfWorkspace, ProtectiveStop
from pushgrasp.hal.real.arm import UR5Arm
from pushgrasp.hal.real.config import GripperConfig, RealConfig
from pushgrasp.hal.real.fake_controller import FakeRG2, FakeURController
from pushgrasp.hal.real.gripper import RG2Gripper
from pushgrasp.kinematics import dh
from pushgrasp.workspace import Workspace

pytestmark = pytest.mark.usefixtures("no_leaked_threads")


CFG = PrimitiveConfig()
WS = Workspace()
TIP = np.array([*CFG.tcp_offset[:3], 1.0])  # fingertip point in tool0 (no tcp rotation)
assert CFG.tcp_offset[3:] == [0.0, 0.0, 0.0]


def cell(fake: FakeURController, mode: str = "tool_io"):
    cfg = RealConfig(host="127.0.0.1", rtde_port=fake.rtde_port, script_port=fake.script_port,
                     rtde_frequency=500.0, gripper=GripperConfig(mode=mode))
    arm = UR5Arm(cfg)
    return arm, RG2Gripper(cfg, connection=arm.connection)


def tips(trace):
    """(t, fingertip xyz, jaw axis xy) along a joint trace."""
    t = np.array([s for s, _ in trace])
    T = np.stack([dh.fk(q) for _, q in trace])
    return t, T @ TIP, T[:, :2, 0]


def near(points, target, tol):
    d = np.linalg.norm(points[:, :3] - np.asarray(target), axis=1)
    return d.min() <= tol, int(np.argmin(d))


@pytest.mark.parametrize("mode", ["tool_io", "urcap"])
def test_grasp_goes_through_the_expected_poses(mode):
    x, y, z, theta = -0.48, 0.05, 0.035, math.radians(30)
    z_grasp = max(z - CFG.grasp_depth, WS.z_table + CFG.grasp_min_height)
    z_above = max(z_grasp + CFG.approach_height, WS.z_table + CFG.travel_height)
    z_lift = z_grasp + CFG.lift_height
    with FakeURController(rg2=FakeRG2(object_width=0.05)) as fake:
        arm, gripper = cell(fake, mode)
        with arm, gripper:
            gripper.close()  # start closed so the grasp has to open first
            t0 = fake.timestamp
            ok = primitives.grasp(arm, gripper, x, y, z, theta, WS, CFG)
            trace = fake.trace_since(t0)
            events = [e for e in fake.events if e[0] > t0]
        assert ok is True
        t, p, jaw = tips(trace)
        hit, i_above = near(p, (x, y, z_above), 0.002)
        assert hit, "fingertips never above the grasp point"
        hit, i_bottom = near(p, (x, y, z_grasp), 0.002)
        assert hit, f"fingertips never at the grasp point; lowest {p[:, 2].min():.4f}"
        assert p[:, 2].min() >= z_grasp - 0.002  # never below the grasp height
        hit, i_lift = near(p[i_bottom:], (x, y, z_lift), 0.002)
        assert hit, "no lift straight up after the grasp"
        i_lift += i_bottom
        assert i_above < i_bottom
        # straight vertical descent between the approach point and the bottom
        seg = p[i_above:i_bottom + 1]
        assert np.abs(seg[:, :2] - [x, y]).max() < 0.002
        # the jaw closes along theta (or theta + pi) at the bottom
        c = jaw[i_bottom] / np.linalg.norm(jaw[i_bottom])
        assert abs(abs(c @ [math.cos(theta), math.sin(theta)]) - 1.0) < 1e-4
        # the gripper opened before the descent and closed while at the bottom
        rg2 = [(te, w) for te, kind, w in events if kind == "rg2"]
        opens = [te for te, w in rg2 if w > 0.1]
        closes = [te for te, w in rg2 if w == 0.0]
        assert opens and opens[0] <= t[i_above]
        assert closes and t[i_bottom] <= closes[-1] <= t[i_lift]
        k = int(np.searchsorted(t, closes[-1]))
        assert np.linalg.norm(p[min(k, len(p) - 1), :3] - [x, y, z_grasp]) < 0.002
        # and it ends at home
        np.testing.assert_allclose(trace[-1][1], CFG.home_joints, atol=0.01)


def test_grasp_without_an_object_fails_by_width():
    with FakeURController(rg2=FakeRG2(object_width=None)) as fake:
        arm, gripper = cell(fake)
        with arm, gripper:
            assert primitives.grasp(arm, gripper, -0.5, 0.0, 0.02, 0.0, WS, CFG) is False


def test_push_goes_through_the_expected_poses():
    x, y, z, theta = -0.60, -0.08, 0.025, math.radians(-20)
    z_push = max(z, WS.z_table + CFG.push_min_height)
    x1, y1 = x + CFG.push_length * math.cos(theta), y + CFG.push_length * math.sin(theta)
    with FakeURController(rg2=FakeRG2()) as fake:
        arm, gripper = cell(fake)
        with arm, gripper:
            t0 = fake.timestamp
            result = primitives.push(arm, gripper, x, y, z, theta, WS, CFG)
            trace = fake.trace_since(t0)
            events = [e for e in fake.events if e[0] > t0]
        assert result.length == pytest.approx(CFG.push_length) and not result.clipped
        t, p, _ = tips(trace)
        hit, i_start = near(p, (x, y, z_push), 0.002)
        assert hit, "fingertips never at the push start"
        hit, i_end = near(p, (x1, y1, z_push), 0.002)
        assert hit, "fingertips never at the push end"
        assert i_start < i_end
        # the stroke is a straight line at the push height, along theta
        stroke = p[i_start:i_end + 1, :3]
        d = np.array([math.cos(theta), math.sin(theta)])
        off = (stroke[:, :2] - [x, y]) @ np.array([-d[1], d[0]])
        assert np.abs(off).max() < 0.002
        assert np.abs(stroke[:, 2] - z_push).max() < 0.002
        along = (stroke[:, :2] - [x, y]) @ d
        assert np.all(np.diff(along) > -1e-6)  # monotonic forward
        # fingers closed before the arm moved (close waits for the width), still closed after
        rg2 = [(te, w) for te, kind, w in events if kind == "rg2"]
        q_first = trace[0][1]
        i_move = next(i for i, (_, q) in enumerate(trace) if np.abs(q - q_first).max() > 1e-9)
        assert rg2 and rg2[0][1] == 0.0 and rg2[0][0] < t[i_move]
        assert fake.rg2.width == pytest.approx(0.0)
        assert p[:, 2].min() >= z_push - 0.002
        np.testing.assert_allclose(trace[-1][1], CFG.home_joints, atol=0.01)


def test_protective_stop_mid_grasp_ends_the_sequence_and_nothing_more_is_sent():
    with FakeURController(rg2=FakeRG2(object_width=0.05)) as fake:
        arm, gripper = cell(fake)
        with arm, gripper:
            fake.fault_during_motion("protective_stop", after=0.1)  # during the approach
            with pytest.raises(ProtectiveStop):
                primitives.grasp(arm, gripper, -0.5, 0.0, 0.03, 0.0, WS, CFG)
            stop_time = next(t for t, kind, v in fake.events if kind == "fault")
            n = len(fake.scripts)
            # the next primitive is refused before sending, too
            with pytest.raises(ProtectiveStop, match="latched"):
                primitives.push(arm, gripper, -0.5, 0.0, 0.03, 0.0, WS, CFG)
            time.sleep(0.1)
            assert len(fake.scripts) == n
            assert not [e for e in fake.events if e[0] > stop_time and e[1] == "program"]
            assert fake.rg2.target > 0.1  # the gripper never got the close command


def test_out_of_workspace_grasp_sends_nothing():
    with FakeURController() as fake:
        arm, gripper = cell(fake)
        with arm, gripper:
            n = len(fake.scripts)
            with pytest.raises(OutOfWorkspace):
                primitives.grasp(arm, gripper, 0.3, 0.0, 0.02, 0.0, WS, CFG)
            time.sleep(0.05)
            assert len(fake.scripts) == n


def test_dry_run_grasp_logs_every_program_and_sends_nothing(caplog):
    with FakeURController() as fake:
        cfg = RealConfig(host="127.0.0.1", rtde_port=fake.rtde_port,
                         script_port=fake.script_port, dry_run=True)
        arm = UR5Arm(cfg)
        gripper = RG2Gripper(cfg, connection=arm.connection)
        with arm, gripper, caplog.at_level(logging.INFO, logger="pushgrasp.hal.real.urscript"):
            gripper.close()
            primitives.grasp(arm, gripper, -0.5, 0.0, 0.03, 0.0, WS, CFG)
        time.sleep(0.05)
        assert fake.scripts == [] and arm.connection.script.bytes_sent == 0
        logged = arm.connection.script.sent
        motions = [s for s in logged if "servoj(" in s]
        assert len(motions) == 4  # approach, descend, lift, home
        assert caplog.text.count("dry run, URScript not sent") == len(logged)


def real_preset() -> PrimitiveConfig:
    """``primitives=real`` as the apps compose it."""
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import register, to_objects

    register()
    with initialize_config_module("pushgrasp.conf", version_base="1.3"):
        cfg = compose("train", overrides=["robot=real", "primitives=real"])
    return to_objects(cfg, "primitives")["primitives"]


def test_real_preset_grasps_at_urscript_default_speeds():
    cfg = real_preset()
    assert cfg.joint_velocity == 1.05 and cfg.grasp_min_height == 0.02
    assert cfg.push_length == PrimitiveConfig().push_length  # the rest is the default preset
    x, y, z, theta = -0.48, 0.05, 0.035, math.radians(30)
    with FakeURController(rg2=FakeRG2(object_width=0.05)) as fake:
        arm, gripper = cell(fake)
        with arm, gripper:
            t0 = fake.timestamp
            assert primitives.grasp(arm, gripper, x, y, z, theta, WS, cfg)
            trace = fake.trace_since(t0)
    t = np.array([s for s, _ in trace])
    q = np.stack([qq for _, qq in trace])
    dt = np.diff(t)
    speed = np.abs(np.diff(q, axis=0)[dt > 0] / dt[dt > 0, None])
    assert speed.max() <= 1.05 * 1.05  # joint speed within URScript's movej default (+5 %)
    _, tip, _ = tips(trace)
    assert tip[:, 2].min() >= WS.z_table + 0.02 - 1e-3  # never below the 2 cm grasp floor
