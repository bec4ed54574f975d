"""Test-case files: hand-made object arrangements in VPG's text format.

One object per line::

    shape r g b x y z rx ry rz

``shape`` is a library shape name (``pushgrasp.hal.sim.objects.SHAPES``) or one of VPG's block
mesh names (``0.obj`` .. ``8.obj``, with or without a directory, as in VPG's own files); colour
r g b in [0, 1]; position x y z in metres in the robot base frame (the shape frame's origin, its
bounding-box centre); rx ry rz in radians, extrinsic x-y-z (``R = Rz Ry Rx``). ``#`` starts a
comment; blank lines are ignored. A malformed line raises :class:`TestCaseError` naming the file
and the line number.

VPG mesh mapping (read from the vertex extents of VPG's ``objects/blocks/*.obj``)::

    0.obj triangular_prism   1.obj arch        2.obj convex_slab   3.obj cuboid
    4.obj cube               5.obj cuboid (*)  6.obj tall_cuboid   7.obj half_cylinder
    8.obj cylinder

(*) ``5.obj`` is not in the public VPG repository we read; it is mapped to the cuboid. VPG's
files carry V-REP's import rotations for its own mesh frames, so a VPG arrangement keeps its
positions here but an object's resting face may differ; the scene settles objects after placing
them.

Shipped cases live in ``pushgrasp/conf/testcases/`` and are named ``challenging/00`` ..
``challenging/02`` and ``novel/00`` .. ``novel/02`` (files ``challenging_00.txt`` ...).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from pushgrasp.atomic import atomic_file
from pushgrasp.hal.sim.objects import SHAPES, ObjectSpec

VPG_MESHES: dict[str, str] = {
    "0.obj": "triangular_prism",
    "1.obj": "arch",
    "2.obj": "convex_slab",
    "3.obj": "cuboid",
    "4.obj": "cube",
    "5.obj": "cuboid",
    "6.obj": "tall_cuboid",
    "7.obj": "half_cylinder",
    "8.obj": "cylinder",
}

SHIPPED_CASES: tuple[str, ...] = tuple(
    f"{group}/{k:02d}" for group in ("challenging", "novel") for k in range(3))


class TestCaseError(ValueError):
    """A test-case file cannot be read or a line in it is malformed."""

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
        if group in ("challenging", "novel") and num.isdigit() and "/" not in num:
            candidate = shipped_dir() / f"{group}_{int(num):02d}.txt"
            if candidate.is_file():
                return candidate
            raise TestCaseError(f"no shipped test case {text!r}; shipped: {list(SHIPPED_CASES)}")
    path = Path(text).expanduser()
    if not path.is_file():
        raise TestCaseError(f"test case {text!r} is neither a file nor a shipped case "
                            f"(shipped: {list(SHIPPED_CASES)})")
    return path


def shape_from_name(token: str) -> str:
    """Library shape for a file's shape token: a library name or a VPG mesh name/path."""
    if token in SHAPES:
        return token
    base = token.replace("\\", "/").rsplit("/", 1)[-1]
    if base in VPG_MESHES:
        return VPG_MESHES[base]
    if base.removesuffix(".obj") in SHAPES:
        return base.removesuffix(".obj")
    raise KeyError(token)


def parse_line(line: str) -> ObjectSpec | None:
    """One line -> ObjectSpec, or None for a blank/comment line. Raises ValueError if malformed."""
    content = line.split("#", 1)[0].strip()
    if not content:
        return None
    tokens = content.split()
    if len(tokens) != 10:
        raise ValueError(f"expected 10 fields 'shape r g b x y z rx ry rz', got {len(tokens)}")
    try:
        shape = shape_from_name(tokens[0])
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
    return ObjectSpec(shape, color, tuple(values[3:6]), tuple(values[6:9]))


def load_testcase(path: str | os.PathLike) -> list[ObjectSpec]:
    """Read a test-case file (a path or a shipped name) into a list of object specs."""
    file = resolve_testcase(path)
    try:
        lines = file.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise TestCaseError(f"cannot read test case {file}: {exc}") from exc
    specs: list[ObjectSpec] = []
    for number, line in enumerate(lines, start=1):
        try:
            spec = parse_line(line)
        except ValueError as exc:
            raise TestCaseError(f"{file}:{number}: {exc}  (line: {line.strip()!r})") from None
        if spec is not None:
            specs.append(spec)
    if not specs:
        raise TestCaseError(f"{file}: no objects (one line per object: shape r g b x y z rx ry rz)")
    return specs


def format_spec(spec: ObjectSpec) -> str:
    """One file line for ``spec``; floats written with ``repr`` so they read back exactly."""
    numbers = (*spec.color, *spec.position, *spec.euler)
    return " ".join([spec.shape, *(repr(float(v)) for v in numbers)])


def dump_testcase(specs: Sequence[ObjectSpec], path: str | os.PathLike,
                  comment: str | None = None) -> Path:
    """Write ``specs`` to ``path`` atomically (temporary file + rename); returns the path."""
    if not specs:
        raise TestCaseError("refusing to write a test case with no objects")
    target = Path(path)
    header = ["# pushgrasp test case: shape r g b x y z rx ry rz (colour 0-1, m, rad)"]
    if comment:
        header += [f"# {c}" for c in comment.splitlines()]
    text = "\n".join(header + [format_spec(s) for s in specs]) + "\n"
    with atomic_file(target) as f:
        f.write(text)
    return target
