"""The object library: sizes, masses, resting poses, contacts, specs and random drops."""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np
import pytest

from pushgrasp.hal.sim import mjcf, objects, shapes
from pushgrasp.hal.sim import samplers as S
from pushgrasp.workspace import Workspace

# Block sizes of the reference notes (VPG's meshes), cm, at the library's resting orientation.
BLOCK_SIZES_CM = {
    "cube": (5, 5, 5),
    "cuboid": (10, 5, 2.5),
    "tall_cuboid": (5, 5, 10),
    "cylinder": (4.5, 4.5, 5),
    "half_cylinder": (5, 5, 2.5),
    "triangular_prism": (9.34, 5, 4.86),
    "arch": (10, 5, 5),
    "convex_slab": (5, 5, 2.5),
}
NOVEL = {"bottle", "cup_small", "cup_medium", "cup_large", "banana", "screwdriver", "scissors",
         "fork", "adjustable_wrench"}


def _scene(specs, elliptic=False):
    """A table plane plus one free body per spec (the scene manager's job, reduced)."""
    s = mujoco.MjSpec()
    s.option.timestep = 0.002
    s.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if elliptic:
        s.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        s.option.impratio = 10
    s.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    for i, sp in enumerate(specs):
        b = s.worldbody.add_body(name=f"object_{i}", pos=list(sp.position), quat=list(sp.quat))
        b.add_freejoint()
        mjcf.add_object(b, sp)
    m = s.compile()
    return m, mujoco.MjData(m)


def test_library_has_the_training_blocks_and_the_papers_novel_objects():
    assert set(BLOCK_SIZES_CM) <= set(shapes.TRAINING_SHAPES) and len(shapes.TRAINING_SHAPES) >= 8
    assert set(shapes.NOVEL_SHAPES) == NOVEL
    assert not set(shapes.TRAINING_SHAPES) & set(shapes.NOVEL_SHAPES)
    for name in (*shapes.TRAINING_SHAPES, *shapes.NOVEL_SHAPES):
        info = shapes.SHAPES[name]
        assert 0.02 <= info.mass <= 0.3, name  # graspable by a 40 N RG2, not weightless
        assert 0.3 <= info.friction <= 1.0, name
        assert len(info.parts) <= 9, name  # few geoms keep contacts few


def test_heldout_shapes_are_in_no_test_case_and_not_trained_on():
    """The held-out set (for choosing settings for non-block objects without Table 4) shares
    no shape with the training blocks, the novel objects or any shipped test case, and has
    hollow, round, flat and boxy members."""
    from importlib import resources

    held = set(shapes.HELDOUT_SHAPES)
    assert held == {"mug", "bowl", "tape_roll", "can", "marker", "spoon", "pliers", "soap_box"}
    assert not held & (set(shapes.TRAINING_SHAPES) | set(shapes.TOY_SHAPES)
                       | set(shapes.NOVEL_SHAPES))
    in_cases = set()
    for f in resources.files("pushgrasp.conf").joinpath("testcases").iterdir():
        if f.name.endswith(".txt"):
            in_cases |= {ln.split()[0] for ln in f.read_text().splitlines()
                         if ln.strip() and not ln.startswith("#")}
    assert in_cases and not held & in_cases
    assert shapes.SHAPE_SETS == {"blocks": shapes.TRAINING_SHAPES, "novel": shapes.NOVEL_SHAPES,
                            "heldout": shapes.HELDOUT_SHAPES, "toys": shapes.TOY_SHAPES,
                            "mixed": shapes.TRAINING_SHAPES + shapes.TOY_SHAPES}
    for name in held:
        info = shapes.SHAPES[name]
        assert 0.02 <= info.mass <= 0.3, name
        assert 0.3 <= info.friction <= 1.0, name
        assert len(info.parts) <= 9, name
        assert max(info.size[:2]) <= 0.15 and min(info.size[:2]) <= 0.11, name  # RG2-sized
    # the tape roll is an open ring: nothing at its centre, walls 1 cm thick
    ring = shapes.SHAPES["tape_roll"]
    assert all(p.kind == "box" for p in ring.parts) and len(ring.parts) == 6


def test_random_specs_resting_are_upright_at_random_yaws():
    ws = Workspace()
    specs = S.RandomDrop(12, shapes=shapes.HELDOUT_SHAPES, resting=True).draw(
        np.random.default_rng(5), ws)
    assert {s.shape for s in specs} <= set(shapes.HELDOUT_SHAPES)
    assert all(s.euler[0] == 0.0 and s.euler[1] == 0.0 for s in specs)
    yaws = [s.euler[2] for s in specs]
    assert all(-math.pi <= y <= math.pi for y in yaws) and np.std(yaws) > 0.5
    tilted = S.RandomDrop(12, shapes=shapes.HELDOUT_SHAPES).draw(np.random.default_rng(5), ws)
    assert any(abs(s.euler[0]) > 0.1 for s in tilted)  # the default: uniform orientations
    with pytest.raises(ValueError, match="at least one shape"):
        S.RandomDrop(2, shapes=())


def test_training_toys_are_unlike_every_test_shape_and_containers_drop_upright():
    """The toys (training shapes other than blocks) share no shape with Table 4 or the held-out
    set, their open containers are square (the test sets' are round), and in random drops the
    containers stand upright at random yaws while the other toys tumble like the blocks."""
    toys = set(shapes.TOY_SHAPES)
    assert len(toys) == 8 and not toys & (set(shapes.NOVEL_SHAPES) | set(shapes.HELDOUT_SHAPES)
                                           | set(shapes.TRAINING_SHAPES))
    upright = {n for n in toys if shapes.SHAPES[n].upright}
    assert upright == {"square_cup", "crate", "tray", "channel"}
    assert not any(shapes.SHAPES[n].upright for n in shapes.SHAPES if n not in toys)
    for name in upright - {"channel"}:  # four walls and a base, all boxes: square, not round
        parts = shapes.SHAPES[name].parts
        assert len(parts) == 5 and all(p.kind == "box" for p in parts), name
    specs = S.RandomDrop(60, shapes=shapes.SHAPE_SETS["mixed"], margin=0.02).draw(
        np.random.default_rng(3), Workspace())
    drawn = {s.shape for s in specs}
    assert drawn & set(shapes.TRAINING_SHAPES) and drawn & toys
    for s in specs:
        flat = s.euler[0] == 0.0 and s.euler[1] == 0.0
        assert flat == (s.shape in upright), s


@pytest.mark.parametrize("name", sorted(BLOCK_SIZES_CM))
def test_block_sizes_match_the_reference(name):
    assert np.allclose(np.array(shapes.SHAPES[name].size) * 100, BLOCK_SIZES_CM[name], atol=1e-9)


def test_mesh_volumes_match_closed_forms():
    # half disc r = 2.5 cm (10-gon) extruded 5 cm
    r = 0.025
    n = 10
    half_polygon = 0.5 * n * r * r * math.sin(math.pi / n)  # area of the inscribed half 10-gon
    assert shapes.SHAPES["half_cylinder"].volume == pytest.approx(half_polygon * 0.05, rel=1e-9)
    # VPG's prism profile: a 9.34 cm x 3.4 mm base band under a trapezoid 4.52 cm high whose
    # top is 3 mm wide, extruded 5 cm
    profile = 0.0934 * 0.0034 + 0.5 * (0.0934 + 0.003) * 0.0452
    assert shapes.SHAPES["triangular_prism"].volume == pytest.approx(profile * 0.05, rel=1e-9)
    # the arch: a 10 x 5 x 5 cm block less a half 12-gon of radius 2.5 cm (6 chords) through y
    arch = 0.1 * 0.05 * 0.05 - 0.5 * 6 * r * r * math.sin(math.pi / 6) * 0.05
    assert shapes.SHAPES["arch"].volume == pytest.approx(arch, rel=1e-9)
    assert shapes.SHAPES["convex_slab"].volume == pytest.approx(0.05 * 0.05 * 0.025, rel=1e-9)


def test_compiled_masses_names_and_resting_heights():
    names = sorted(shapes.SHAPES)
    specs = [objects.ObjectSpec(n, (0.5, 0.5, 0.5),
                          (-1.0 + 0.3 * (i % 6), -1.0 + 0.4 * (i // 6),
                           shapes.SHAPES[n].half_extents[2] + 0.002)) for i, n in enumerate(names)]
    m, d = _scene(specs)
    for i, n in enumerate(names):
        body = m.body(f"object_{i}")
        assert m.body_mass[body.id] == pytest.approx(shapes.SHAPES[n].mass, rel=1e-6), n
        geoms = [m.geom(g).name for g in range(m.ngeom) if m.geom_bodyid[g] == body.id]
        assert geoms and all(g.startswith(f"object_{i}_") for g in geoms)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    qpos = d.qpos.reshape(-1, 7)
    qvel = d.qvel.reshape(-1, 6)
    for i, n in enumerate(names):
        # identity is a resting pose: the centre ends half a height above the table, upright
        assert qpos[i, 2] == pytest.approx(shapes.SHAPES[n].half_extents[2], abs=1.5e-3), n
        assert abs(qpos[i, 3]) > math.cos(math.radians(3) / 2), n  # tilted less than 3 degrees
        assert np.linalg.norm(qvel[i, :3]) < 1e-3, n
    # few contacts per object at rest (MuJoCo speed with 26 objects)
    per_body = np.zeros(m.nbody, int)
    for c in d.contact[: d.ncon]:
        per_body[max(m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2])] += 1
    held = [m.body(f"object_{i}").id for i, n in enumerate(names) if n in shapes.HELDOUT_SHAPES]
    assert np.delete(per_body, held).max() <= 16
    assert per_body[held].max() <= 24  # the baseless tape roll: 6 staves on the table (8 a run)


def test_object_spec_pose_and_validation():
    e = (0.3, -0.7, 1.2)
    spec = objects.ObjectSpec("cube", (0.1, 0.2, 0.3), (-0.5, 0.1, 0.05), e)
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array(e), "XYZ")  # MuJoCo's extrinsic x-y-z, an independent oracle
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    assert np.allclose(spec.pose[:3, :3], R.reshape(3, 3), atol=1e-12)
    assert np.allclose(spec.pose[:3, 3], (-0.5, 0.1, 0.05))
    back = spec.with_pose(spec.pose)
    assert np.allclose(back.pose, spec.pose, atol=1e-12)
    with pytest.raises(ValueError, match="unknown object shape 'sphere'"):
        objects.ObjectSpec("sphere", (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="color"):
        objects.ObjectSpec("cube", (0, 0, 2), (0, 0, 0))
    with pytest.raises(ValueError, match="position"):
        objects.ObjectSpec("cube", (0, 0, 0), (0, float("nan"), 0))


def test_random_drop_is_seeded_inside_and_apart():
    ws = Workspace()
    a = S.RandomDrop(26).draw(np.random.default_rng(3), ws)
    b = S.RandomDrop(26).draw(np.random.default_rng(3), ws)
    c = S.RandomDrop(26).draw(np.random.default_rng(4), ws)
    assert a == b and a != c
    assert {s.shape for s in a} <= set(shapes.TRAINING_SHAPES)
    assert all(s.color in objects.PALETTE for s in a)
    assert all(ws.contains(s.position[0], s.position[1], margin=0.1) for s in a)
    assert all(s.position[2] > ws.z_table + 0.05 for s in a)
    # nothing starts in contact (layers keep bounding spheres apart)
    m, d = _scene(a)
    mujoco.mj_forward(m, d)
    assert all(c.dist >= 0 for c in d.contact[: d.ncon])
    with pytest.raises(ValueError, match="unknown object shape"):
        S.RandomDrop(2, shapes=("cube", "ball"))


def test_dropped_random_blocks_come_to_rest_on_the_table():
    ws = Workspace()
    specs = S.RandomDrop(10).draw(np.random.default_rng(0), ws)
    m, d = _scene(specs, elliptic=True)
    for _ in range(5000):  # 10 s: a cylinder lying against a half-cylinder creeps for 8-9 s
        mujoco.mj_step(m, d)
    qpos = d.qpos.reshape(-1, 7)
    speeds = np.linalg.norm(d.qvel.reshape(-1, 6)[:, :3], axis=1)
    assert speeds.max() < 2e-3
    assert qpos[:, 2].max() < 0.12  # on the table (or on each other), none left in the air
    assert all(ws.contains(x, y) for x, y in qpos[:, :2])


def _edge_distance(ws: Workspace, x: float, y: float) -> float:
    return min(x - ws.x_min, ws.x_max - x, y - ws.y_min, ws.y_max - y)


def test_border_share_puts_that_share_of_objects_at_the_edge():
    ws = Workspace()
    base = S.RandomDrop(10).draw(np.random.default_rng(3), ws)
    # the default draws exactly what it drew before the option existed
    assert base == S.BorderDrop(10, border_share=0.0).draw(np.random.default_rng(3), ws)
    assert not any(s.keep_xy for s in base)
    specs = S.BorderDrop(10, border_share=0.3, border_band=0.02).draw(np.random.default_rng(3),
                                                                       ws)
    edge = [_edge_distance(ws, *s.position[:2]) for s in specs]
    # the last round(0.3 * 10) = 3 start inside the workspace within 2 cm of its edge and keep
    # their x, y in the drop; the other 7 are VPG's central drop (10 cm from every edge)
    assert [s.keep_xy for s in specs] == [False] * 7 + [True] * 3
    assert all(0.0 <= e <= 0.02 for e in edge[7:])
    assert all(e >= 0.1 - 1e-12 for e in edge[:7])
    # over many draws every side is used and the band is filled, not one line of it
    many = S.BorderDrop(200, border_share=1.0).draw(np.random.default_rng(1), ws)
    sides = {int(np.argmin([s.position[0] - ws.x_min, ws.x_max - s.position[0],
                            s.position[1] - ws.y_min, ws.y_max - s.position[1]])) for s in many}
    assert sides == {0, 1, 2, 3}
    spread = [_edge_distance(ws, *s.position[:2]) for s in many]
    assert max(spread) > 0.025 and min(spread) < 0.005
    for bad in ({"border_share": 1.5}, {"border_share": -0.1}):
        with pytest.raises(ValueError, match="border_share must be in"):
            S.BorderDrop(4, **bad)
    with pytest.raises(ValueError, match="border_band must be in"):
        S.BorderDrop(4, border_share=0.5, border_band=0.0)


def _footprint(spec) -> np.ndarray:
    """The corners (4, 2) of a block's footprint at its resting pose turned by its yaw."""
    hx, hy, _ = shapes.SHAPES[spec.shape].half_extents
    c, s = math.cos(spec.euler[2]), math.sin(spec.euler[2])
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array(spec.position[:2])


def _root(parent: list[int], i: int) -> int:
    while parent[i] != i:
        i = parent[i]
    return i


def _separation(a: np.ndarray, b: np.ndarray) -> float:
    """The largest gap between two convex polygons along their edge normals (> 0: apart; the
    exact distance for two rectangles side by side at one yaw)."""
    best = -np.inf
    for poly in (a, b):
        for k in range(len(poly)):
            e = poly[(k + 1) % len(poly)] - poly[k]
            n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            pa, pb = a @ n, b @ n
            best = max(best, pb.min() - pa.max(), pa.min() - pb.max())
    return float(best)


def test_packed_layout_packs_grids_2mm_apart_inside_the_workspace():
    """``PackedGrid``: every footprint lies 5 cm inside the workspace, none overlaps
    another; objects 2 mm apart form same-shape, same-yaw grids, and different grids stay at
    least 1 cm apart."""
    ws = Workspace()
    sizes = []
    for seed in range(12):
        specs = S.PackedGrid(10).draw(np.random.default_rng(seed), ws)
        assert len(specs) == 10 and all(s.euler[:2] == (0.0, 0.0) for s in specs)
        feet = [_footprint(s) for s in specs]
        lo, hi = np.array([ws.x_min, ws.y_min]) + 0.05, np.array([ws.x_max, ws.y_max]) - 0.05
        for s, f in zip(specs, feet, strict=True):
            assert np.all(f.min(axis=0) >= lo - 1e-9) and np.all(f.max(axis=0) <= hi + 1e-9)
            # resting on the table, 1 mm above it
            assert s.position[2] == pytest.approx(shapes.SHAPES[s.shape].half_extents[2] + 0.001)
        parent = list(range(10))
        root = functools.partial(_root, parent)
        seps = {}
        for i in range(10):
            for j in range(i + 1, 10):
                seps[i, j] = sep = _separation(feet[i], feet[j])
                assert sep >= 0.002 - 1e-9  # nothing overlaps, nothing closer than the gap
                if abs(sep - 0.002) < 1e-9:
                    assert specs[i].shape == specs[j].shape
                    assert specs[i].euler[2] == specs[j].euler[2]
                    parent[root(i)] = root(j)
        for (i, j), sep in seps.items():
            if root(i) != root(j):
                assert sep >= 0.01 - 1e-9
        groups = [sum(root(i) == r for i in range(10)) for r in set(map(root, range(10)))]
        sizes += groups
    # grids from single objects to 3 x 3 are drawn
    assert min(sizes) == 1 and max(sizes) >= 6 and sum(g >= 4 for g in sizes) >= 5
    # seeded: the same draw twice
    assert (S.PackedGrid(10).draw(np.random.default_rng(4), ws)
            == S.PackedGrid(10).draw(np.random.default_rng(4), ws))
    with pytest.raises(ValueError, match="no room for 60 packed objects"):
        S.PackedGrid(60).draw(np.random.default_rng(0), ws)
    with pytest.raises(ValueError, match=r"packed gap must be in \[0, 0.02\] m"):
        S.PackedGrid(4, gap=-0.001)
    with pytest.raises(ValueError, match="unknown object shape 'ball'"):
        S.PackedGrid(4, shapes=("ball",))
