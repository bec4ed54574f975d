"""The primitives in the MuJoCo cell: grasping a cube, an empty grasp, a push along theta."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushgrasp.control import primitives
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.sim.objects import ObjectSpec

sim_world = pytest.importorskip("pushgrasp.hal.sim.world")

CFG = PrimitiveConfig()
N_ROT = 36


@pytest.fixture(scope="module")
def world():
    return sim_world.SimWorld(seed=0)


def _cube_state(world):
    (T,) = world.scene.object_poses().values()
    return T


def test_isolated_cube_is_grasped_and_lifted_in_19_of_20_seeded_trials(world):
    ws = world.workspace
    successes = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        x = rng.uniform(-0.60, -0.40)
        y = rng.uniform(-0.12, 0.12)
        yaw = rng.uniform(-math.pi, math.pi)
        world.scene.place([ObjectSpec("cube", (0.9, 0.3, 0.2), (x, y, 0.026), (0, 0, yaw))])
        T = _cube_state(world)
        # what a policy would do: the pixel under the centre, the nearest of the 36 rotations to
        # a face normal, the cube's top as the surface height
        row, col = ws.xy_to_pixel(T[0, 3], T[1, 3])
        gx, gy = ws.pixel_to_xy(row, col)
        theta = round(yaw / (2 * math.pi / N_ROT)) * 2 * math.pi / N_ROT
        ok = primitives.grasp(world.arm, world.gripper, gx, gy, T[2, 3] + 0.025, theta, ws, CFG)
        lifted = _cube_state(world)[2, 3] > ws.z_table + 0.08
        successes += bool(ok and lifted)
        world.gripper.open()
    assert successes >= 19, successes


def test_grasp_on_empty_table_fails(world):
    world.scene.place([ObjectSpec("cube", (0.2, 0.2, 0.9), (-0.65, -0.15, 0.026))])
    before = _cube_state(world).copy()
    ok = primitives.grasp(world.arm, world.gripper, -0.45, 0.10, 0.0, 0.5, world.workspace, CFG)
    assert ok is False
    assert world.gripper.width() < CFG.grasp_success_width
    assert np.allclose(_cube_state(world)[:3, 3], before[:3, 3], atol=1e-3)  # nothing disturbed
    assert world.scene.check_fault() is None


@pytest.mark.parametrize("rotation", [0, 9, 21, 30])
def test_push_moves_a_block_8_to_12_cm_along_theta(world, rotation):
    theta = rotation * 2 * math.pi / N_ROT
    d = np.array([math.cos(theta), math.sin(theta)])
    centre = np.array([-0.50, 0.0])
    world.scene.place([ObjectSpec("cube", (0.3, 0.8, 0.3), (*centre, 0.026), (0, 0, theta))])
    p0 = _cube_state(world)[:2, 3].copy()
    # start just behind the block: half the cube, the closed fingers' half thickness, 5 mm
    start = p0 - (0.025 + 0.010 + 0.005) * d
    tracking = []
    execute = world.arm.execute

    def tracked(trajectory, stop_on_contact=False):
        execute(trajectory, stop_on_contact=stop_on_contact)
        tracking.append(world.arm.last_tracking.max_tcp_error)

    world.arm.execute = tracked
    try:
        res = primitives.push(world.arm, world.gripper, *start, 0.012, theta, world.workspace,
                              CFG)
    finally:
        del world.arm.execute
    world.scene.settle()
    moved = _cube_state(world)[:2, 3] - p0
    along = float(moved @ d)
    across = float(abs(moved @ (-d[1], d[0])))
    assert 0.08 <= along <= 0.12, (along, across)
    assert across < 0.02
    assert res.length == pytest.approx(0.10) and not res.clipped
    assert tracking[2] <= 1e-3  # TCP tracking error during the push stroke (target <= 1 mm)
    assert world.scene.check_fault() is None


def test_fingers_landing_on_a_long_object_fail_without_a_fault(world):
    # the open jaw (11 cm) straddles the 19 cm bottle's axis: the fingers land on it
    world.scene.place([ObjectSpec("bottle", (0.2, 0.4, 0.8), (-0.5, 0.0, 0.033))])
    before = _cube_state(world).copy()
    ok = primitives.grasp(world.arm, world.gripper, -0.5, 0.0, 0.064, 0.0, world.workspace, CFG)
    assert ok is False
    assert world.scene.check_fault() is None
    assert np.allclose(world.arm.joint_positions(), CFG.home_joints, atol=1e-3)
    assert np.linalg.norm(_cube_state(world)[:2, 3] - before[:2, 3]) < 0.03


def _row_of_three_cubes(world, yaw):
    """Three 5 cm cubes in a row along ``yaw``, 2 mm apart (a packed grid's row); their xy."""
    c, s = math.cos(yaw), math.sin(yaw)
    world.scene.place([ObjectSpec("cube", (0.9, 0.3, 0.2), (-0.5 + k * 0.052 * c,
                                                            k * 0.052 * s, 0.026), (0, 0, yaw))
                       for k in (-1, 0, 1)])
    return {n: T[:2, 3].copy() for n, T in world.scene.object_poses().items()}


@pytest.mark.parametrize("yaw", [0.0, 1.2])
def test_a_guarded_descent_onto_packed_neighbours_fails_without_shoving_them(yaw):
    """The middle cube of a row packed 2 mm apart, jaw along the row: the open fingers come
    down on the outer cubes' tops. With ``robot.arm.contact_stop_force=150`` (about a real UR5's
    protective stop) the descent stops there, the grasp fails and no cube moves 2 mm; without
    the guard the descent presses on and shoves the neighbours (3-12 mm measured)."""
    from pushgrasp.hal.sim.config import SimConfig

    shifts = {}
    for force in (150.0, 0.0):
        cfg = SimConfig()
        cfg.arm.contact_stop_force = force
        w = sim_world.SimWorld(cfg, seed=0)
        before = _row_of_three_cubes(w, yaw)
        ok = primitives.grasp(w.arm, w.gripper, -0.5, 0.0, 0.052, yaw, w.workspace, CFG)
        assert ok is False and w.scene.check_fault() is None
        shifts[force] = max(float(np.linalg.norm(T[:2, 3] - before[n]))
                            for n, T in w.scene.object_poses().items())
    assert shifts[150.0] < 0.002, shifts
    assert shifts[0.0] > 0.003, shifts


@pytest.mark.parametrize("shape_set", ["novel", "heldout", "toys"])
def test_novel_objects_are_graspable_but_not_trivially(world, shape_set):
    """Grasp each novel (held-out novel, training toy) object at the centre of its largest
    part, jaw at 0, 45 and 90 degrees to the object's x axis: every object can be grasped, not
    every grasp succeeds."""
    from pushgrasp.hal.sim.shapes import SHAPE_SETS, SHAPES

    results = {}
    for name in SHAPE_SETS[shape_set]:
        info = SHAPES[name]
        part = max(info.parts, key=lambda p: p.volume)
        results[name] = []
        for theta in (0.0, math.pi / 4, math.pi / 2):
            world.scene.place([ObjectSpec(name, (0.5, 0.5, 0.5),
                                          (-0.5, 0.0, info.half_extents[2] + 0.001))])
            T = _cube_state(world)
            p = T[:3, :3] @ np.array(part.pos) + T[:3, 3]
            top = T[2, 3] + info.half_extents[2]  # top of the bounding box: what a heightmap sees
            ok = primitives.grasp(world.arm, world.gripper, p[0], p[1], top, theta,
                                  world.workspace, CFG)
            results[name].append(bool(ok and _cube_state(world)[2, 3] > 0.08))
            world.gripper.open()
            assert world.scene.check_fault() is None
    assert all(any(r) for r in results.values()), results
    rate = np.mean([r for rs in results.values() for r in rs])
    assert 0.4 <= rate <= 0.9, results


def _grasp_held(world, name, dx, theta, cfg):
    """Grasp ``name`` (lying at (-0.5, 0), yaw 0) ``dx`` along its x axis from its origin, the
    top of its bounding box as the surface height; True when it is still in the hand at home."""
    from pushgrasp.hal.sim.shapes import SHAPES

    info = SHAPES[name]
    world.scene.place([ObjectSpec(name, (0.5, 0.5, 0.5),
                                  (-0.5, 0.0, info.half_extents[2] + 0.001))])
    ok = primitives.grasp(world.arm, world.gripper, -0.5 + dx, 0.0, 2 * info.half_extents[2],
                          theta, world.workspace, cfg)
    held = bool(ok and _cube_state(world)[2, 3] > world.workspace.z_table + 0.08)
    world.gripper.open()
    assert world.scene.check_fault() is None
    return held


def test_round_bodies_stay_in_the_hand_on_the_way_home(world):
    """The lying bottle (d 6.4 cm) pinched 1.5 cm off its middle: at the paper's 3 cm depth the
    pads sit 2 mm above its widest point and it is squeezed out on the way home; the default
    3.6 cm reaches below it and the bottle arrives home in the hand, at any jaw angle tried."""
    for deg in (-12, 0, 12):
        assert _grasp_held(world, "bottle", 0.015, math.pi / 2 + math.radians(deg), CFG), deg
    paper = PrimitiveConfig(grasp_depth=0.03)
    assert not _grasp_held(world, "bottle", 0.015, math.pi / 2, paper)


@pytest.mark.parametrize("name", ["scissors", "fork", "adjustable_wrench"])
def test_flat_objects_are_pinched_near_the_table(world, name):
    """6-8 mm thick tools: with the fingertips 2 mm above the table (default) the pads pinch
    them and lift them home; at 6 mm they cannot hold the scissors at all."""
    assert _grasp_held(world, name, 0.0, math.pi / 2, CFG)
    if name == "scissors":
        assert not _grasp_held(world, name, 0.0, math.pi / 2,
                               PrimitiveConfig(grasp_min_height=0.006))
