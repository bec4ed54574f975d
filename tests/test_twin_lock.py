"""The twin's one world lock: every reader of its MuJoCo state outside the controller's thread
(the table's side channel, the workcell's success checks, the camera's state copy, the true
camera pose) holds it, checked by ``hal.twin.lock``: an unlocked read raises, so a path that
forgets the lock fails here deterministically instead of racing the controller's mj_step."""

from __future__ import annotations

import os
import threading

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")
pytest.importorskip("pyrealsense2")

from pushgrasp.control.config import PrimitiveConfig  # noqa: E402
from pushgrasp.hal.sim.objects import ObjectSpec  # noqa: E402
from pushgrasp.hal.sim.world import SimWorld  # noqa: E402
from pushgrasp.hal.twin.cell import TwinCell  # noqa: E402
from pushgrasp.hal.twin.config import TwinConfig  # noqa: E402
from pushgrasp.hal.twin.lock import WorldLockError, check_world_lock  # noqa: E402
from pushgrasp.workcell import Workcell  # noqa: E402


@pytest.fixture(scope="module")
def cell():
    with TwinCell(TwinConfig(time_scale=4.0), seed=0, check_lock=True) as c:
        yield c


def test_an_unlocked_read_of_the_world_raises_and_a_locked_one_does_not(cell):
    with pytest.raises(WorldLockError, match="TwinCell.lock"):
        _ = cell.world.data.qpos[0]
    with pytest.raises(WorldLockError):
        cell.world.gripper.width()  # through the simulation's own devices too
    with pytest.raises(WorldLockError):
        _ = cell.scene.world.model  # the scene hands out the same, checked world
    with cell.lock:
        assert np.isfinite(cell.world.data.qpos[:6]).all()
        assert cell.world.gripper.width() > 0


def test_the_table_channel_and_the_workcell_checks_take_the_lock(cell):
    scene = cell.scene
    scene.reset(3, np.random.default_rng(0))
    assert len(scene.object_poses()) == 3 and len(scene.objects) == 3 and scene.settled
    scene.place([ObjectSpec("cube", (0.9, 0.3, 0.2), (-0.5, 0.0, 0.026))])
    wc = Workcell.from_world(cell, PrimitiveConfig(), seed=0)
    assert wc.objects_left() == 1 and wc.objects_pushed_out() == 0 and wc.needs_reset() is None
    scene.watch_lifts()
    assert scene.lifted_since_watch() == [] and scene.remove_lifted() == 0
    assert scene.check_fault() is None
    assert scene.recover() is None and scene.count_in_workspace() == 1


def test_the_camera_and_the_true_pose_take_the_lock(cell):
    T = cell.true_camera_pose
    assert T.shape == (4, 4) and np.allclose(T, cell.twin_camera.true_pose)
    cell.connect()
    try:
        frame = cell.camera.read()  # the state copy is taken under the lock, rendered outside
    finally:
        cell.disconnect()
    assert frame.depth.shape == (cell.camera.intrinsics.height, cell.camera.intrinsics.width)


def test_the_check_needs_the_controllers_reentrant_lock_and_leaves_the_simulation_alone():
    world = SimWorld(seed=0)
    with pytest.raises(TypeError, match="RLock"):
        check_world_lock(world, threading.Lock())
    assert type(world) is SimWorld  # robot=sim: no check, no lock, the class untouched
    assert np.isfinite(world.data.qpos).all()
