"""Perception on real simulated frames: heights against the simulator's object poses and exact
geometry, and change detection on scripted pushes with depth noise on."""

from __future__ import annotations

import math
import os

import cv2
import numpy as np
import pytest

pytest.importorskip("mujoco")
os.environ.setdefault("MUJOCO_GL", "egl")

from pushgrasp.bench.perception import flat_top_mask, sim_true_heights  # noqa: E402
from pushgrasp.control.config import PrimitiveConfig  # noqa: E402
from pushgrasp.control.primitives import push  # noqa: E402
from pushgrasp.hal.sim.config import SimConfig  # noqa: E402
from pushgrasp.hal.sim.objects import ObjectSpec  # noqa: E402
from pushgrasp.hal.sim.shapes import SHAPES  # noqa: E402
from pushgrasp.hal.sim.world import SimWorld  # noqa: E402
from pushgrasp.perception.change import change_detected, changed_pixels, pdd  # noqa: E402
from pushgrasp.perception.config import ChangeConfig  # noqa: E402
from pushgrasp.perception.heightmap import heightmaps  # noqa: E402

FLAT = [
    ObjectSpec("cube", (0.9, 0.2, 0.1), (-0.56, 0.06, 0.025), (0.0, 0.0, 0.3)),
    ObjectSpec("cuboid", (0.1, 0.8, 0.2), (-0.42, -0.10, 0.0125), (0.0, 0.0, 1.0)),
    ObjectSpec("tall_cuboid", (0.2, 0.3, 0.9), (-0.62, -0.13, 0.05), (0.0, 0.0, -0.4)),
    ObjectSpec("cube", (0.9, 0.9, 0.1), (-0.38, 0.14, 0.025), (0.0, 0.0, 0.9)),
]


def _world(noise: float = 0.0, seed: int = 0) -> SimWorld:
    cfg = SimConfig()
    cfg.camera.depth_noise_std = noise
    world = SimWorld(cfg, seed=seed)
    for dev in (world.arm, world.gripper, world.camera):
        dev.connect()
    return world


def _footprint(ws, T: np.ndarray, half: tuple[float, float, float]) -> np.ndarray:
    """Cells whose centre lies inside the box footprint of an upright object at pose T."""
    rows, cols = ws.shape
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    d = np.stack([ws.x_min + (cc + 0.5) * ws.resolution - T[0, 3],
                  ws.y_min + (rr + 0.5) * ws.resolution - T[1, 3]], axis=-1)
    local = d @ T[:2, :2]  # into the object frame (upright: rotation about z only)
    return (np.abs(local[..., 0]) <= half[0]) & (np.abs(local[..., 1]) <= half[1])


@pytest.fixture(scope="module")
def flat_scene():
    world = _world()
    world.scene.place(FLAT)
    return world


def test_object_tops_match_heights_from_the_object_poses(flat_scene):
    world = flat_scene
    hm = heightmaps(world.camera.read(), world.workspace)
    poses = world.scene.object_poses()
    k = np.ones((3, 3), np.uint8)
    for spec, (name, T) in zip(FLAT, poses.items(), strict=True):
        assert abs(T[2, 2]) > 0.999, f"{name} should rest upright"
        half = SHAPES[spec.shape].half_extents
        top = T[2, 3] + half[2] - world.workspace.z_table
        inside = _footprint(world.workspace, T, half)
        inner = cv2.erode(inside.astype(np.uint8), k).astype(bool)
        assert inner.sum() > 100
        assert np.abs(hm.height[inner] - top).max() <= 0.003, name
        # footprint within one pixel: nothing tall outside the grown footprint
        grown = cv2.dilate(inside.astype(np.uint8), k).astype(bool)
        near = cv2.dilate(inside.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
        assert not ((hm.height > 0.5 * top) & near & ~grown).any(), name


def test_dropped_clutter_matches_ray_cast_truth_on_object_tops():
    world = _world(noise=0.001, seed=3)
    world.scene.reset(8)
    truth = sim_true_heights(world)
    hm = heightmaps(world.camera.read(), world.workspace)
    tops = flat_top_mask(truth)
    assert tops.sum() > 300
    err = np.abs(hm.height - truth)[tops]
    assert np.percentile(err, 99) <= 0.003 and np.median(err) <= 0.0015
    table = np.isfinite(truth) & (truth == 0) & ~cv2.dilate(
        (truth > 0).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert np.percentile(hm.height[table], 99) <= 0.003


def _push_at(world, x, y, theta):
    ws = world.workspace
    push(world.arm, world.gripper, x, y, ws.z_table + 0.01, theta, ws, PrimitiveConfig())
    world.step(50)


@pytest.mark.parametrize("method", ["pdd", "pixel_count"])
def test_change_fires_on_a_moved_block_not_on_empty_pushes_or_noise(method):
    cfg = ChangeConfig(method=method)
    world = _world(noise=0.001, seed=5)
    world.scene.place([FLAT[0], FLAT[1]])
    read = lambda: heightmaps(world.camera.read(), world.workspace)  # noqa: E731
    h0 = read()
    h1 = read()  # second capture of the same still scene: only the noise differs
    assert not change_detected(h0, h1, cfg)
    assert pdd(h0, h1) > 10.0, "raw PDD is dominated by noise: the dead band is needed"

    before = world.scene.object_poses()
    _push_at(world, -0.645, -0.02, math.pi / 2)  # empty strip beside the cube
    after = world.scene.object_poses()
    assert max(np.linalg.norm(after[n][:3, 3] - before[n][:3, 3]) for n in before) < 0.001
    h2 = read()
    assert not change_detected(h1, h2, cfg)

    cube = after["object_0"][:3, 3]
    _push_at(world, cube[0] - 0.07, cube[1], 0.0)  # straight into the cube along +x
    moved = np.linalg.norm(world.scene.object_poses()["object_0"][:3, 3] - cube)
    assert moved > 0.02
    h3 = read()
    assert change_detected(h2, h3, cfg)
    assert changed_pixels(h2, h3) > 3 * cfg.pixel_count_threshold
