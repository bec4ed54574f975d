"""The digital twin: the real adapters (``UR5Arm``, ``RG2Gripper``) drive the MuJoCo cell through
the fake controller's RTDE, URScript and dashboard, and what they read is MuJoCo's.

Oracles are the simulation's own state (object poses, finger joints, arm ``qpos``), never the
adapters' reports. Every cell runs at ``time_scale=4`` on a one-cube table.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest

from pushgrasp.control import primitives
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import ProtectiveStop
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.twin.cell import TwinCell
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.kinematics import dh
from pushgrasp.perception.heightmap import heightmaps

pytestmark = pytest.mark.usefixtures("no_leaked_threads")

CFG = PrimitiveConfig()
CUBE = 0.05  # m, the library's cube


def cube_at(x: float, y: float, yaw: float = 0.0) -> list[ObjectSpec]:
    return [ObjectSpec("cube", (0.9, 0.3, 0.2), (x, y, CUBE / 2 + 0.001), (0, 0, yaw))]


@pytest.fixture
def cell():
    with TwinCell(TwinConfig(time_scale=4.0), seed=0, check_lock=True) as c:
        yield c  # an unlocked read of the twin's world raises in these tests


def locked(cell: TwinCell, read):
    """``read()`` under the twin's world lock."""
    with cell.lock:
        return read()


def cube_pose(cell: TwinCell) -> np.ndarray:
    (T,) = cell.scene.object_poses().values()
    return T


def wait_until(predicate, timeout: float = 3.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def test_state_is_mujocos(cell):
    time.sleep(0.05)
    with cell.controller.lock:
        q_sim = cell.world.data.qpos[:6].copy()
        T_sim = cell.world.arm.tcp_pose()
    np.testing.assert_allclose(cell.arm.joint_positions(), q_sim, atol=1e-6)
    state = cell.arm.connection.state()
    np.testing.assert_allclose(state["actual_TCP_pose"], us.pose_to_vector(T_sim), atol=1e-6)
    assert cell.gripper.width() == pytest.approx(locked(cell, cell.world.gripper.width),
                                                 abs=1e-3)


def test_a_grasp_through_the_real_adapters_lifts_the_cube(cell):
    cell.scene.place(cube_at(-0.5, 0.03, 0.3))
    T = cube_pose(cell)
    ws = cell.workspace
    gx, gy = ws.pixel_to_xy(*ws.xy_to_pixel(T[0, 3], T[1, 3]))
    theta = round(0.3 / (math.pi / 18)) * math.pi / 18
    ok = primitives.grasp(cell.arm, cell.gripper, gx, gy, T[2, 3] + CUBE / 2, theta, ws, CFG)
    with cell.controller.lock:
        z = cube_pose(cell)[2, 3]
        fingers = cell.world.gripper.width()
    assert ok
    assert z > ws.z_table + 0.08  # the cube rose in MuJoCo
    # success was read from the width the controller reported: the MuJoCo fingers' gap
    assert cell.gripper.width() == pytest.approx(fingers, abs=1e-3)
    assert fingers == pytest.approx(CUBE, abs=4e-3)
    assert cell.controller.errors == []


def test_a_grasp_on_the_empty_table_fails(cell):
    cell.scene.place(cube_at(-0.65, -0.15))
    before = cube_pose(cell)[:3, 3].copy()
    ok = primitives.grasp(cell.arm, cell.gripper, -0.45, 0.10, 0.0, 0.5, cell.workspace, CFG)
    assert ok is False
    assert cell.gripper.width() < CFG.grasp_success_width
    np.testing.assert_allclose(cube_pose(cell)[:3, 3], before, atol=1e-3)


def test_a_push_through_the_real_adapters_changes_the_heightmap(cell):
    ws = cell.workspace
    cell.scene.place(cube_at(-0.52, 0.0))
    before = heightmaps(cell.camera.read(), ws).height
    primitives.push(cell.arm, cell.gripper, -0.52 - 0.06, 0.0, 0.01, 0.0, ws, CFG)
    after = heightmaps(cell.camera.read(), ws).height
    x_cube = cube_pose(cell)[0, 3]
    assert x_cube > -0.52 + 0.02  # pushed along +x in MuJoCo
    cols = np.arange(before.shape[1])

    def centroid(h):
        mask = h > 0.02
        assert mask.any()
        return float(np.average(np.broadcast_to(cols, h.shape)[mask]))

    moved = (centroid(after) - centroid(before)) * ws.resolution
    assert moved == pytest.approx(x_cube + 0.52, abs=0.01)  # the heightmap shows the same move


def test_rg_grip_moves_the_mujoco_fingers(cell):
    ch = cell.arm.connection.script
    ch.send(us.program(["rg_grip(30, 20)"]))
    width = cell.world.gripper.width
    wait_until(lambda: abs(locked(cell, width) - 0.03) < 2e-3, what="fingers at 30 mm")
    ch.send(us.program(["set_tool_digital_out(0, True)"]))  # tool output: closes
    wait_until(lambda: locked(cell, width) < 1e-3, what="fingers closed")
    wait_until(lambda: cell.gripper.width() < 1e-3, what="the width reported closed")


def test_contact_force_over_the_limit_is_a_protective_stop(cell):
    cell.controller.force_limit = 20.0
    cell.scene.place(cube_at(-0.5, 0.0))
    T = cube_pose(cell)
    # a push told the table is empty there: the closed fingers come down on the cube's top
    with pytest.raises(ProtectiveStop):
        primitives.push(cell.arm, cell.gripper, T[0, 3], T[1, 3], 0.0, 0.0, cell.workspace,
                        CFG)
    assert cell.controller.safety_mode == 3
    assert ("fault", "force_limit") in [(k, v) for _, k, v in cell.controller.events]
    wait_until(lambda: locked(cell, lambda: np.abs(cell.world.data.qvel[:6]).max()) < 0.01,
               1.0, "the arm at rest where it stopped")
    q = locked(cell, lambda: cell.world.data.qpos[:6].copy())
    time.sleep(0.1)
    np.testing.assert_allclose(locked(cell, lambda: cell.world.data.qpos[:6].copy()), q,
                               atol=1e-3)


def test_unknown_urscript_is_a_script_error_not_a_traceback(cell):
    q0 = cell.arm.joint_positions()
    cell.arm.connection.script.send(us.program(["movej([0, 0, 0, 0, 0, 0])", "fly_to_mars()"]))
    wait_until(lambda: cell.controller.errors, what="a script error")
    assert "unknown function fly_to_mars()" in cell.controller.errors[-1]
    wait_until(lambda: "fly_to_mars" in cell.arm.connection.recent_messages(),
               what="the error as an RTDE text message")
    time.sleep(0.05)
    np.testing.assert_allclose(cell.arm.joint_positions(), q0, atol=1e-4)  # nothing ran


@pytest.mark.parametrize("scale, rate, substeps", [(1.0, 500.0, 1), (4.0, 125.0, 4)])
def test_time_scale_and_rate_drive_the_clock(scale, rate, substeps):
    with TwinCell(TwinConfig(time_scale=scale, controller_rate=rate), seed=0) as c:
        conn = c.arm.connection
        s0 = conn.next_state(conn.state().seq)  # a package just arrived: not a stale one
        w0 = time.monotonic()
        time.sleep(0.5)
        s1 = conn.next_state(conn.state().seq)
        wall = time.monotonic() - w0
    assert c.plant.substeps == substeps  # 2 ms physics steps per controller tick
    elapsed = s1.timestamp - s0.timestamp
    ticks = round(elapsed * rate)
    assert elapsed == pytest.approx(ticks / rate, abs=1e-9)  # whole ticks of 1/rate
    # never faster than time_scale x wall time (a late loop catches up at most 20 ms of wall)
    assert elapsed <= scale * (wall + 0.02) + 2 / rate
    assert elapsed > 0.5 * scale * wall  # and not far behind it (a loaded machine lags)


def test_a_port_in_use_is_one_line_naming_it():
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    port = holder.getsockname()[1]
    try:
        with pytest.raises(OSError, match=f"127.0.0.1:{port}.*port 0"):
            TwinCell(TwinConfig(rtde_port=port), seed=0)
    finally:
        holder.close()


@pytest.mark.parametrize("bad, match", [({"controller_rate": 250.0}, "controller_rate"),
                                        ({"time_scale": 0.0}, "time_scale"),
                                        ({"force_limit": -1.0}, "force_limit"),
                                        ({"rtde_port": 70000}, "rtde_port")])
def test_bad_twin_config_names_the_key(bad, match):
    with pytest.raises(ValueError, match=match):
        TwinConfig(**bad)


def test_runtime_state_is_reported(cell):
    cell.arm.connection.script.send(us.program(["sleep(1.0)"]))
    wait_until(lambda: cell.arm.connection.state()["runtime_state"] == rtde.RUNTIME_PLAYING,
               what="the program playing")


def test_mujoco_tracks_the_commanded_samples_within_2mm(cell):
    """The arm follows the controller's commanded joint samples (a grasp's servoj stream): the
    flange, by the package's FK of MuJoCo's joints, within 2 mm of the command's at each tick."""
    errors, owned = [], []
    step = cell.plant.step

    def recording_step(dt, q, qd, qdd):
        step(dt, q, qd, qdd)
        if np.abs(qd).max() > 1e-6:  # moving
            errors.append(np.linalg.norm(dh.fk(np.asarray(q))[:3, 3] - dh.fk(cell.plant.q)[:3, 3]))
        owned.append(cell.lock._is_owned())  # the controller's thread steps under the lock

    cell.plant.step = recording_step
    cell.scene.place(cube_at(-0.5, 0.03))
    T = cube_pose(cell)
    assert primitives.grasp(cell.arm, cell.gripper, T[0, 3], T[1, 3], T[2, 3] + CUBE / 2, 0.0,
                            cell.workspace, CFG)
    assert len(errors) > 500  # ticks of motion
    assert max(errors) < 0.002
    assert all(owned)
