"""Test-case files: parsing, round trip, errors naming file and line, shipped arrangements."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from pushgrasp.hal.sim import testcases as tc
from pushgrasp.hal.sim.objects import NOVEL_SHAPES, SHAPES, TRAINING_SHAPES, ObjectSpec
from pushgrasp.workspace import Workspace


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(7)
    specs = [ObjectSpec(str(rng.choice(sorted(SHAPES))), tuple(rng.uniform(0, 1, 3)),
                        tuple(rng.uniform(-0.7, -0.3, 3)), tuple(rng.uniform(-math.pi, math.pi, 3)))
             for _ in range(12)]
    path = tc.dump_testcase(specs, tmp_path / "sub" / "case.txt", comment="two\nlines")
    assert tc.load_testcase(path) == specs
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
    assert specs[1].euler == (0.1, 0.2, 0.3)
    assert set(tc.VPG_MESHES) == {f"{k}.obj" for k in range(9)}
    assert set(tc.VPG_MESHES.values()) <= set(TRAINING_SHAPES)


@pytest.mark.parametrize("line, message", [
    ("cube 1 0 0 -0.5 0 0.03 0 0", "expected 10 fields"),
    ("cube 1 0 0 -0.5 0 0.03 0 0 0 7", "expected 10 fields"),
    ("sphere 1 0 0 -0.5 0 0.03 0 0 0", "unknown shape 'sphere'"),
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


def test_shipped_names_resolve():
    assert len(tc.SHIPPED_CASES) == 6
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


@pytest.mark.parametrize("name", tc.SHIPPED_CASES)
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


@pytest.fixture(scope="module")
def world():
    sim = pytest.importorskip("pushgrasp.hal.sim.world")
    return sim.SimWorld(seed=0)


@pytest.mark.parametrize("name", tc.SHIPPED_CASES)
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
