"""Test-case files: parsing, round trip, errors naming file and line, shipped arrangements."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from pushgrasp.hal.sim import testcases as tc
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.sim.shapes import NOVEL_SHAPES, SHAPES, TRAINING_SHAPES
from pushgrasp.workspace import Workspace


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(7)
    specs = [ObjectSpec(str(rng.choice(sorted(SHAPES))), tuple(rng.uniform(0, 1, 3)),
                        tuple(rng.uniform(-0.7, -0.3, 3)), tuple(rng.uniform(-math.pi, math.pi, 3)))
             for _ in range(12)]
    path = tc.dump_testcase(specs, tmp_path / "sub" / "case.txt", comment="two\nlines")
    back = tc.read_testcase(path)
    assert [(s.shape, s.color, s.position) for s in back] == [
        (s.shape, s.color, s.position) for s in specs]  # repr floats read back exactly
    for k, (a, b) in enumerate(zip(back, specs, strict=True)):  # through V-REP's Euler order
        assert np.allclose(a.rotation, b.rotation, atol=1e-12)
        assert a.source == f"{path}:{k + 4}"  # after 3 comment lines
    text = path.read_text()
    assert text.startswith("# pushgrasp test case") and "# two\n# lines\n" in text
    assert [p.name for p in path.parent.iterdir()] == ["case.txt"]  # no temporary left behind


def test_comments_blank_lines_and_vpg_mesh_names(tmp_path):
    path = tmp_path / "vpg.txt"
    path.write_text(
        "# a VPG file\n\n"
        "/home/user/meshes/blocks/4.obj 0.3 0.4 0.5 -0.6 -0.1 0.026 0 0 1.5   # trailing comment\n"
        "   \n"
        "0.obj 1 0 0 -0.5 0.1 0.03 0.1 0.2 0.3\n"
        "banana 0 1 0 -0.4 0 0.02 0 0 0\n")
    specs = tc.load_testcase(path)
    assert [s.shape for s in specs] == ["cube", "triangular_prism", "banana"]
    assert specs[0].color == (0.3, 0.4, 0.5) and specs[0].position == (-0.6, -0.1, 0.026)
    # V-REP's order R = Rx Ry Rz, then the mesh's frame; a library name has none
    assert np.allclose(specs[1].rotation, tc.vrep_euler_to_matrix((0.1, 0.2, 0.3))
                       @ np.array(tc.VPG_FRAMES["0.obj"]))
    assert np.allclose(specs[0].rotation, tc.vrep_euler_to_matrix((0, 0, 1.5)))
    assert set(tc.VPG_MESHES) == {f"{k}.obj" for k in (0, 1, 2, 3, 4, 6, 7, 8)}  # no 5.obj
    assert set(tc.VPG_MESHES.values()) <= set(TRAINING_SHAPES)


def test_vrep_euler_order():
    """R = Rx(rx) Ry(ry) Rz(rz), checked against rotations built axis by axis."""
    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R = np.eye(3)
        R[i, i] = R[j, j] = c
        R[i, j], R[j, i] = -s, s
        return R

    e = (0.3, -1.1, 2.5)
    assert np.allclose(tc.vrep_euler_to_matrix(e), rot(0, e[0]) @ rot(1, e[1]) @ rot(2, e[2]))
    assert np.allclose(tc.matrix_to_vrep_euler(tc.vrep_euler_to_matrix(e)), e)


@pytest.mark.parametrize("line, message", [
    ("cube 1 0 0 -0.5 0 0.03 0 0", "expected 10 fields"),
    ("cube 1 0 0 -0.5 0 0.03 0 0 0 7", "expected 10 fields"),
    ("sphere 1 0 0 -0.5 0 0.03 0 0 0", "unknown shape 'sphere'"),
    ("5.obj 1 0 0 -0.5 0 0.03 0 0 0", "unknown shape '5.obj'"),
    ("cube 1 0 zero -0.5 0 0.03 0 0 0", "field b is not a number"),
    ("cube 1 0 0 -0.5 nan 0.03 0 0 0", "field y is not finite"),
    ("cube 1 0 2 -0.5 0 0.03 0 0 0", "colour must lie in"),
])
def test_malformed_line_names_file_and_line(tmp_path, line, message):
    path = tmp_path / "bad.txt"
    path.write_text("# header\ncube 1 0 0 -0.5 0 0.03 0 0 0\n\n" + line + "\n")
    with pytest.raises(tc.TestCaseError) as err:
        tc.load_testcase(path)
    assert f"{path}:4:" in str(err.value) and message in str(err.value)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(tc.TestCaseError, match="neither a file nor a shipped case"):
        tc.load_testcase(tmp_path / "nope.txt")
    with pytest.raises(tc.TestCaseError, match="no shipped test case"):
        tc.load_testcase("challenging/07")
    (tmp_path / "empty.txt").write_text("# nothing\n")
    with pytest.raises(tc.TestCaseError, match="no objects"):
        tc.load_testcase(tmp_path / "empty.txt")
    with pytest.raises(tc.TestCaseError, match="no objects"):
        tc.dump_testcase([], tmp_path / "x.txt")


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "case.txt"
    old = [ObjectSpec("cube", (1, 0, 0), (-0.5, 0, 0.026))]
    tc.dump_testcase(old, path)

    def fail(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        tc.dump_testcase([ObjectSpec("arch", (0, 1, 0), (-0.4, 0, 0.026))], path)
    assert tc.load_testcase(path) == old
    assert [p.name for p in tmp_path.iterdir()] == ["case.txt"]


def test_no_object_inside_the_workspace_names_the_file(tmp_path):
    path = tmp_path / "parked.txt"
    path.write_text("4.obj 1 0 0 -0.9 0.3 0.026 0 0 0\n6.obj 0 1 0 -0.6 0 -726.5 0 0 0\n")
    before = path.read_bytes()
    with pytest.raises(tc.TestCaseError, match=f"{path}: no object inside the workspace"):
        tc.load_testcase(path)
    assert path.read_bytes() == before  # a user's file is never modified


def test_shipped_names_resolve():
    assert len(tc.SHIPPED_CASES) == 9
    for name in tc.SHIPPED_CASES:
        group, num = name.split("/")
        path = tc.resolve_testcase(name)
        assert path.name == f"{group}_{num}.txt" and path.is_file()
        assert tc.resolve_testcase(f"{group}_{num}") == path
        assert tc.resolve_testcase(str(path)) == path


def _footprint_corners(spec: ObjectSpec) -> np.ndarray:
    """Base-frame corners of the spec's bounding box (8, 3)."""
    h = np.array(SHAPES[spec.shape].half_extents)
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    return c @ spec.rotation.T + np.array(spec.position)


MADE_UP = [n for n in tc.SHIPPED_CASES if not n.startswith("challenging")]
VPG_CASES = {"challenging/00": "test-10-obj-00.txt", "challenging/01": "test-10-obj-01.txt",
             "challenging/02": "test-10-obj-02.txt"}
DATA = os.path.join(os.path.dirname(__file__), "data", "vpg_blocks")


@pytest.mark.parametrize("name", MADE_UP)
def test_shipped_cases_are_well_formed(name):
    ws = Workspace()
    specs = tc.load_testcase(name)
    assert 5 <= len(specs) <= 15
    for s in specs:
        corners = _footprint_corners(s)
        assert all(ws.contains(x, y, margin=0.005) for x, y in corners[:, :2]), (name, s)
        assert corners[:, 2].min() >= ws.z_table - 1e-9, (name, s)  # nothing starts in the table
    shapes = {s.shape for s in specs}
    if name.startswith("novel"):
        assert shapes <= set(NOVEL_SHAPES) and len(shapes) >= 5
    else:
        assert shapes <= set(TRAINING_SHAPES)
        # axis-aligned footprints; gap = distance between two of them (0 if they overlap)
        boxes = [(_footprint_corners(s)[:, :2].min(0), _footprint_corners(s)[:, :2].max(0))
                 for s in specs]
        gap = np.array([[np.linalg.norm(np.maximum(0, np.maximum(lo2 - hi1, lo1 - hi2)))
                         if i != j else np.inf for j, (lo2, hi2) in enumerate(boxes)]
                        for i, (lo1, hi1) in enumerate(boxes)]).min(axis=1)
        isolated = gap > 0.05
        assert isolated.sum() == 1, gap  # one sanity-check object far from the arrangement
        assert np.all(gap[~isolated] <= 0.005), gap  # the others packed tightly, <= 5 mm apart


@pytest.mark.parametrize("name", sorted(VPG_CASES))
def test_shipped_challenging_cases_are_vpgs_files(name, caplog):
    """challenging/00-02 are VPG's files, credited; the objects VPG parks outside
    the workspace (or that fell below the table) are left out and logged once."""
    path = tc.resolve_testcase(name)
    notice = (path.parent / "NOTICE").read_text()
    assert "BSD 2-Clause" in notice and VPG_CASES[name].replace(".txt", "") in notice
    every = tc.read_testcase(name)
    assert len(every) == 10
    with caplog.at_level("INFO", logger="pushgrasp.hal.sim.testcases"):
        inside = tc.load_testcase(name)
    ws = Workspace()
    expected = [s for s in every if ws.contains(*s.position[:2]) and s.position[2] > 0]
    assert inside == expected and 3 <= len(inside) <= 6
    parked = [r for r in caplog.records if "not placed" in r.getMessage()]
    assert len(parked) == 1 and f"{10 - len(inside)} of 10" in parked[0].getMessage()


def _mesh(name):
    v, f = [], []
    for line in open(os.path.join(DATA, name)):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return np.array(v), np.array(f)


def _library_distance(shape: str, points: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points in the shape's frame to the library shape (negative
    inside): min over its convex parts (exact for boxes and cylinders; for a convex mesh the
    largest face-plane distance)."""
    import mujoco

    out = np.full(len(points), np.inf)
    for part in SHAPES[shape].parts:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(part.quat, dtype=float))
        q = (points - np.asarray(part.pos)) @ R.reshape(3, 3)  # into the part's frame
        if part.kind == "box":
            d = np.abs(q) - np.asarray(part.size)
        elif part.kind == "cylinder":
            d = np.stack([np.linalg.norm(q[:, :2], axis=1) - part.size[0],
                          np.abs(q[:, 2]) - part.size[1]], axis=1)
        else:
            v, f = np.asarray(part.vertices), np.asarray(part.faces)
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            out = np.minimum(out, ((points[:, None, :] - v[f[:, 0]][None]) * n[None]).sum(-1)
                             .max(axis=1))
            continue
        sd = np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
        out = np.minimum(out, sd)
    return out


# the mesh file's frame -> the library shape's frame: the identity, but for 2.obj, whose plate
# the file holds thin along x and turned 15 degrees about x (the library plate lies flat)
_C, _S = math.cos(math.radians(15)), math.sin(math.radians(15))
FILE_TO_LIBRARY = {"2.obj": np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
                   @ np.array([[1, 0, 0], [0, _C, _S], [0, -_S, _C]])}


@pytest.mark.parametrize("mesh", sorted(tc.VPG_MESHES))
def test_library_shape_has_the_vpg_meshs_geometry(mesh):
    """Every vertex of VPG's mesh lies within 1 mm of the library shape's surface, their
    extents agree within 1 mm and their volumes within 5 % (VPG's blocks have 2 mm bevels on
    every edge, which the library's sharp edges cover)."""
    v, f = _mesh(mesh)
    u = (v - 0.5 * (v.min(0) + v.max(0))) @ FILE_TO_LIBRARY.get(mesh, np.eye(3)).T
    shape = tc.VPG_MESHES[mesh]
    d = _library_distance(shape, u)
    assert np.abs(d).max() < 0.001, (mesh, shape, np.abs(d).max())
    assert np.allclose(u.max(0), SHAPES[shape].half_extents, atol=0.001)
    assert np.allclose(-u.min(0), SHAPES[shape].half_extents, atol=0.001)
    a, b, c = u[f[:, 0]], u[f[:, 1]], u[f[:, 2]]
    volume = abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)
    assert SHAPES[shape].volume == pytest.approx(volume, rel=0.05)


def test_vpg_lines_place_each_mesh_at_rest_on_the_table():
    """Placed by our loader, VPG's mesh (through its file-to-library map) rests on the table as
    V-REP saved it: for every line of the shipped cases that lies on the table, parked ones
    included, the lowest vertex is 1.0 +- 0.3 mm above it (V-REP's contact margin) and the
    object sits on a face (at least 3 vertices within 1 mm of the lowest). A wrong Euler order
    or mesh frame puts them up to 46 mm into the table or in the air."""
    seen = set()
    for name in VPG_CASES:
        for spec in tc.read_testcase(name):
            if spec.position[2] < 0:
                continue  # fell below the table in V-REP
            mesh = next(m for m in tc.VPG_MESHES if spec.source and tc.VPG_MESHES[m] == spec.shape)
            v, _ = _mesh(mesh)
            u = (v - 0.5 * (v.min(0) + v.max(0))) @ FILE_TO_LIBRARY.get(mesh, np.eye(3)).T
            world = u @ spec.rotation.T + np.array(spec.position)
            low = world[:, 2].min()
            assert low == pytest.approx(0.001, abs=0.0003), (spec.source, mesh, low)
            assert (world[:, 2] < low + 0.001).sum() >= 3, spec.source
            seen.add(mesh)
    assert seen == set(tc.VPG_MESHES) - {"3.obj"}  # 3.obj is in no VPG case


@pytest.fixture(scope="module")
def world():
    sim = pytest.importorskip("pushgrasp.hal.sim.world")
    return sim.SimWorld(seed=0)


@pytest.mark.parametrize("name", sorted(VPG_CASES))
def test_vpg_case_settles_without_moving(world, name):
    """Placed and settled, nothing inside the workspace moves more than 2 mm or 2 degrees, no
    fault, and the count in the workspace is the file's."""
    specs = tc.load_testcase(name)
    world.scene.place(specs)
    assert world.scene.settled and world.scene.check_fault() is None
    assert world.scene.count_in_workspace() == len(specs) == len(
        [s for s in tc.read_testcase(name) if tc.inside_workspace(s, world.workspace)])
    poses = world.scene.object_poses()
    for obj, spec in zip(world.scene.objects, specs, strict=True):
        T = poses[obj.name]
        moved = np.linalg.norm(T[:3, 3] - np.array(spec.position))
        turned = math.degrees(math.acos(np.clip((np.trace(spec.rotation.T @ T[:3, :3]) - 1) / 2,
                                                -1, 1)))
        assert moved < 0.002 and turned < 2.0, (spec.source, moved, turned)


def test_overlapping_placement_names_file_and_lines(world, tmp_path):
    path = tmp_path / "overlap.txt"
    path.write_text("# two cubes 2 cm apart: 3 cm into each other\n"
                    "4.obj 1 0 0 -0.50 0.0 0.026 0 0 0\n"
                    "cube 0 1 0 -0.48 0.0 0.026 0 0 0\n")
    with pytest.raises(tc.TestCaseError) as err:
        world.scene.place(tc.load_testcase(path))
    msg = str(err.value)
    assert f"{path}:2 (cube) overlaps {path}:3 (cube)" in msg or \
        f"{path}:3 (cube) overlaps {path}:2 (cube)" in msg
    assert "overlaps" in msg and "\n" not in msg
    path.write_text("cube 1 0 0 -0.5 0.0 0.015 0 0 0\n")  # 1 cm into the table
    with pytest.raises(tc.TestCaseError, match=f"{path}:1 \\(cube\\) overlaps the table by 10"):
        world.scene.place(tc.load_testcase(path))
    path.write_text("cube 1 0 0 -0.5 0.0 0.0265 0 0 0\n")  # 1.5 mm: within tolerance
    world.scene.place(tc.load_testcase(path))
    assert world.scene.count_in_workspace() == 1


@pytest.mark.parametrize("name", MADE_UP)
def test_shipped_case_settles_in_the_simulation_inside_the_workspace(world, name):
    specs = tc.load_testcase(name)
    world.scene.place(specs)
    assert world.scene.settled, f"{name} did not come to rest"
    assert world.scene.count_in_workspace() == len(specs)
    assert world.scene.objects_out() == []
    assert world.scene.check_fault() is None
    # settling kept the arrangement: every object within 1 cm of where the file put it
    poses = world.scene.object_poses()
    for obj, spec in zip(world.scene.objects, specs, strict=True):
        moved = np.linalg.norm(poses[obj.name][:2, 3] - np.array(spec.position[:2]))
        assert moved < 0.01, (name, spec.shape, moved)
