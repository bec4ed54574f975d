"""Test-case files: hand-made object arrangements in VPG's text format, read as V-REP did.

One object per line::

    shape r g b x y z rx ry rz

``shape`` is a library shape name (``pushgrasp.hal.sim.shapes.SHAPES``) or one of VPG's block
mesh names (``0.obj`` .. ``8.obj``, with or without a directory, as in VPG's own files); colour
r g b in [0, 1]; position x y z in metres in V-REP's world frame, which is the robot base frame
of this project (the workspace box is VPG's); rx ry rz in radians, composed as V-REP composes
its Euler angles: ``R = Rx(rx) Ry(ry) Rz(rz)`` (VPG's ``setup_sim_camera`` inverts it so). The
pose is that of the object's frame, whose origin is the centre of its bounding box. ``#`` starts
a comment; blank lines are ignored. A malformed line raises :class:`TestCaseError` naming the
file and the line number. A user's file is only ever read.

**VPG's mesh frames.** V-REP re-frames a mesh it imports, so the angles of a VPG line refer to a
frame that is turned against the ``.obj`` file's own axes by a fixed rotation per mesh. The
table below gives, per mesh, the library shape that stands for it and ``VPG_FRAMES[mesh]``: the
rotation from the library shape's frame to V-REP's frame of the mesh, so that the object of a
line ``mesh ... x y z rx ry rz`` is the library shape at position (x, y, z) and orientation
``Rx(rx) Ry(ry) Rz(rz) @ VPG_FRAMES[mesh]``. Every library shape equals its mesh in the mesh's
file frame (centred on its bounding box) within 1 mm, except ``2.obj``, a 50 x 50 x 25 mm
plate that the file holds thin along x and turned 15 degrees about x; its library plate lies
flat, and its frame rotation absorbs the 15 degrees.

How the frames were found (from VPG's meshes ``objects/blocks/*.obj`` and its test cases
``simulation/test-cases/test-10-obj-00..02.txt``): for each mesh, of the 24 axis permutations
times a turn of 0 or +-15 degrees about the file's x axis, the rotation kept is the one that
sets every object of those cases (parked ones included) at rest on the table, its lowest vertex
1.0 mm above it (V-REP's contact margin; the spread over the lines of one mesh is 0.02-0.19 mm,
against 4-8 mm with the Euler angles composed as Rz Ry Rx), on a face, and inside no other
object. The candidates that tie are the mesh's own symmetries, except for the arch, whose
legs-down and legs-up frames differ by the two arches of ``test-10-obj-00`` that enclose the
standing cylinder: only one frame leaves no overlap. ``3.obj`` appears in none of VPG's 11
test cases; its frame is the file's (the identity).

==========  ==================  ==========================================
mesh        library shape       VPG_FRAMES (rows)
==========  ==================  ==========================================
0.obj       triangular_prism    [0 0 1] [0 -1 0] [1 0 0]
1.obj       arch                [0 0 1] [0 -1 0] [1 0 0]
2.obj       convex_slab         [0 0 -1] [0 -1 0] [-1 0 0]
3.obj       cuboid              identity (no VPG case uses it)
4.obj       cube                identity (any axis permutation: a cube)
6.obj       tall_cuboid         identity
7.obj       half_cylinder       [0 0 1] [-1 0 0] [0 -1 0]
8.obj       cylinder            [0 0 1] [0 1 0] [-1 0 0]
==========  ==================  ==========================================

VPG has no ``5.obj``; naming it is an unknown-mesh error.

**Parked and fallen objects.** A VPG file lists more objects than lie in the workspace: VPG
parks the others outside on purpose, and in some files one object lies hundreds of metres below
the table (it fell off in V-REP when the case was saved; the counts per file:
docs/PERFORMANCE_NOTES.md, "VPG's test-case files").
:func:`load_testcase` returns only the objects whose centre lies inside the workspace box (over
its square, above the table, below its ceiling); the others are not placed and are reported
once in the log (``logging``, this module's logger). A case with no object inside is an error.
:func:`read_testcase` returns every line.

Shipped cases live in ``pushgrasp/conf/testcases/``: ``challenging/00`` .. ``02`` are VPG's
``test-10-obj-00`` .. ``02`` (BSD 2-Clause, credited in ``NOTICE`` there), ``novel/00`` .. ``02``
are this project's novel-object arrangements, and ``packed/00`` .. ``02`` are this project's
earlier made-up packed-block arrangements (files ``challenging_00.txt`` ... ``packed_02.txt``).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from pushgrasp.atomic import atomic_file
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.sim.rotations import matrix_to_euler
from pushgrasp.hal.sim.shapes import SHAPES
from pushgrasp.workspace import Workspace

log = logging.getLogger(__name__)

VPG_MESHES: dict[str, str] = {
    "0.obj": "triangular_prism",
    "1.obj": "arch",
    "2.obj": "convex_slab",
    "3.obj": "cuboid",
    "4.obj": "cube",
    "6.obj": "tall_cuboid",
    "7.obj": "half_cylinder",
    "8.obj": "cylinder",
}

_IDENTITY = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
# library shape frame -> V-REP's frame of the mesh (see the module doc for how they were found)
VPG_FRAMES: dict[str, tuple[tuple[int, int, int], ...]] = {
    "0.obj": ((0, 0, 1), (0, -1, 0), (1, 0, 0)),
    "1.obj": ((0, 0, 1), (0, -1, 0), (1, 0, 0)),
    "2.obj": ((0, 0, -1), (0, -1, 0), (-1, 0, 0)),
    "3.obj": _IDENTITY,
    "4.obj": _IDENTITY,
    "6.obj": _IDENTITY,
    "7.obj": ((0, 0, 1), (-1, 0, 0), (0, -1, 0)),
    "8.obj": ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),
}

SHIPPED_GROUPS: tuple[str, ...] = ("challenging", "novel", "packed")
SHIPPED_CASES: tuple[str, ...] = tuple(
    f"{group}/{k:02d}" for group in SHIPPED_GROUPS for k in range(3))


class TestCaseError(ValueError):
    """A test-case file cannot be read, a line in it is malformed, or its arrangement cannot be
    placed (objects overlapping, nothing inside the workspace, a settle that never ends)."""

    __test__ = False  # not a pytest test class


def shipped_dir() -> Path:
    """Directory of the shipped test-case files (works for editable and wheel installs)."""
    return Path(str(resources.files("pushgrasp.conf") / "testcases"))


def resolve_testcase(name: str | os.PathLike) -> Path:
    """Path of a test case given a shipped name (``"challenging/00"``, ``"novel_01"``) or a path."""
    text = os.fspath(name)
    key = text.replace("\\", "/").removesuffix(".txt")
    for sep in ("/", "_", "-"):
        group, _, num = key.partition(sep)
        if group in SHIPPED_GROUPS and num.isdigit() and "/" not in num:
            candidate = shipped_dir() / f"{group}_{int(num):02d}.txt"
            if candidate.is_file():
                return candidate
            raise TestCaseError(f"no shipped test case {text!r}; shipped: {list(SHIPPED_CASES)}")
    path = Path(text).expanduser()
    if not path.is_file():
        raise TestCaseError(f"test case {text!r} is neither a file nor a shipped case "
                            f"(shipped: {list(SHIPPED_CASES)})")
    return path


def vrep_euler_to_matrix(euler: Sequence[float]) -> np.ndarray:
    """V-REP's Euler angles: ``R = Rx(rx) @ Ry(ry) @ Rz(rz)`` for ``euler = (rx, ry, rz)``."""
    rx, ry, rz = (float(a) for a in euler)
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return np.array([
        [cy * cz, -cy * sz, sy],
        [cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy],
        [sx * sz - cx * sy * cz, sx * cz + cx * sy * sz, cx * cy],
    ])


def matrix_to_vrep_euler(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`vrep_euler_to_matrix` (ry in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=np.float64)
    ry = math.asin(float(np.clip(R[0, 2], -1.0, 1.0)))
    if abs(R[0, 2]) < 1.0 - 1e-9:
        rx = math.atan2(-R[1, 2], R[2, 2])
        rz = math.atan2(-R[0, 1], R[0, 0])
    else:  # gimbal lock: put everything in rx
        rz = 0.0
        rx = math.atan2(R[2, 1], R[1, 1])
    return (rx, ry, rz)


def shape_from_name(token: str) -> tuple[str, np.ndarray]:
    """Library shape and frame rotation (library frame -> the line's frame) of a shape token:
    a library name (identity) or a VPG mesh name or path (``VPG_FRAMES``)."""
    if token in SHAPES:
        return token, np.eye(3)
    base = token.replace("\\", "/").rsplit("/", 1)[-1]
    if base in VPG_MESHES:
        return VPG_MESHES[base], np.asarray(VPG_FRAMES[base], dtype=np.float64)
    raise KeyError(token)


def parse_line(line: str, source: str | None = None) -> ObjectSpec | None:
    """One line -> ObjectSpec, or None for a blank/comment line. Raises ValueError if malformed."""
    content = line.split("#", 1)[0].strip()
    if not content:
        return None
    tokens = content.split()
    if len(tokens) != 10:
        raise ValueError(f"expected 10 fields 'shape r g b x y z rx ry rz', got {len(tokens)}")
    try:
        shape, frame = shape_from_name(tokens[0])
    except KeyError:
        raise ValueError(f"unknown shape {tokens[0]!r}; use one of {sorted(SHAPES)} or a VPG "
                         f"mesh name {sorted(VPG_MESHES)}") from None
    values = []
    for field, tok in zip(("r", "g", "b", "x", "y", "z", "rx", "ry", "rz"), tokens[1:],
                          strict=True):
        try:
            v = float(tok)
        except ValueError:
            raise ValueError(f"field {field} is not a number: {tok!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"field {field} is not finite: {tok!r}")
        values.append(v)
    color = tuple(values[0:3])
    if not all(0.0 <= c <= 1.0 for c in color):
        raise ValueError(f"colour must lie in [0, 1], got {color}")
    R = vrep_euler_to_matrix(values[6:9]) @ frame
    return ObjectSpec(shape, color, tuple(values[3:6]), matrix_to_euler(R), source)


def read_testcase(path: str | os.PathLike) -> list[ObjectSpec]:
    """Every object of a test-case file (a path or a shipped name), parked ones included; each
    spec's ``source`` is ``"<file>:<line>"``."""
    file = resolve_testcase(path)
    try:
        lines = file.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise TestCaseError(f"cannot read test case {file}: {exc}") from exc
    specs: list[ObjectSpec] = []
    for number, line in enumerate(lines, start=1):
        try:
            spec = parse_line(line, f"{file}:{number}")
        except ValueError as exc:
            raise TestCaseError(f"{file}:{number}: {exc}  (line: {line.strip()!r})") from None
        if spec is not None:
            specs.append(spec)
    if not specs:
        raise TestCaseError(f"{file}: no objects (one line per object: shape r g b x y z rx ry rz)")
    return specs


def inside_workspace(spec: ObjectSpec, workspace: Workspace) -> bool:
    """True if the object's centre lies inside the workspace box (over its square, above the
    table surface, below its ceiling): the objects a test case means to be cleared."""
    x, y, z = spec.position
    ws = workspace
    return ws.contains(x, y) and ws.z_table <= z <= ws.z_table + ws.z_max


def load_testcase(path: str | os.PathLike, workspace: Workspace | None = None
                  ) -> list[ObjectSpec]:
    """The objects of a test case that lie inside the workspace (see the module doc); the
    parked and fallen ones are reported once in the log and left out."""
    ws = workspace or Workspace()
    specs = read_testcase(path)
    inside = [s for s in specs if inside_workspace(s, ws)]
    parked = [s for s in specs if not inside_workspace(s, ws)]
    if not inside:
        raise TestCaseError(f"{resolve_testcase(path)}: no object inside the workspace "
                            f"x [{ws.x_min}, {ws.x_max}], y [{ws.y_min}, {ws.y_max}] m above the "
                            f"table; move at least one there")
    if parked:
        where = ", ".join(f"{s.source} ({s.shape} at "
                          f"{', '.join(f'{v:.3g}' for v in s.position)})" for s in parked)
        log.info("test case %s: %d of %d objects lie outside the workspace or below the table "
                 "and are not placed: %s", resolve_testcase(path), len(parked), len(specs), where)
    return inside


def format_spec(spec: ObjectSpec) -> str:
    """One file line for ``spec`` (V-REP's Euler order); floats written with ``repr``."""
    numbers = (*spec.color, *spec.position, *matrix_to_vrep_euler(spec.rotation))
    return " ".join([spec.shape, *(repr(float(v)) for v in numbers)])


def dump_testcase(specs: Sequence[ObjectSpec], path: str | os.PathLike,
                  comment: str | None = None) -> Path:
    """Write ``specs`` to ``path`` atomically (temporary file + rename); returns the path."""
    if not specs:
        raise TestCaseError("refusing to write a test case with no objects")
    target = Path(path)
    header = ["# pushgrasp test case: shape r g b x y z rx ry rz (colour 0-1, m, rad; "
              "R = Rx Ry Rz as in V-REP)"]
    if comment:
        header += [f"# {c}" for c in comment.splitlines()]
    text = "\n".join(header + [format_spec(s) for s in specs]) + "\n"
    with atomic_file(target) as f:
        f.write(text)
    return target


def testcase_files(directory: str | os.PathLike) -> list[Path]:
    """Every ``*.txt`` in ``directory``, sorted by name (``scenario=vpg``)."""
    d = Path(directory).expanduser()
    if not d.is_dir():
        raise TestCaseError(f"test-case directory {os.fspath(directory)!r} does not exist; set "
                            f"scenario.testcase_dir to a folder of test-case .txt files (e.g. "
                            f"VPG's simulation/test-cases)")
    files = sorted(p for p in d.glob("*.txt") if p.is_file())
    if not files:
        raise TestCaseError(f"test-case directory {d} holds no *.txt file")
    return files
