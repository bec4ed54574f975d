"""One object to place: ``ObjectSpec`` (a library shape, its colour and its pose), and the
palette random objects are coloured from.

``ObjectSpec.euler`` is (rx, ry, rz) in radians, extrinsic x-y-z: ``R = Rz(rz) Ry(ry) Rx(rx)``
(``rotations``). The shapes are ``shapes.SHAPES``; the samplers that draw random objects are in
``samplers``; ``mjcf.add_object`` builds an object's geoms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pushgrasp.hal.sim.rotations import euler_to_matrix, euler_to_quat, matrix_to_euler
from pushgrasp.hal.sim.shapes import SHAPES, ShapeInfo

# Tableau-10, the palette VPG colours its blocks with (RGB 0-1).
PALETTE: tuple[tuple[float, float, float], ...] = tuple(
    (r / 255.0, g / 255.0, b / 255.0) for r, g, b in [
        (78, 121, 167), (89, 161, 79), (156, 117, 95), (242, 142, 43), (237, 201, 72),
        (186, 176, 172), (255, 87, 89), (176, 122, 161), (118, 183, 178), (255, 157, 167)])


# --------------------------------------------------------------------------------------------
# Object specs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectSpec:
    """One object to place: library shape, RGB colour (0-1), position (m) and Euler angles (rad).

    ``position`` is the shape frame's origin (its bounding-box centre) in the robot base frame;
    ``euler`` = (rx, ry, rz), extrinsic x-y-z (``R = Rz Ry Rx``).
    """

    shape: str
    color: tuple[float, float, float]
    position: tuple[float, float, float]
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # where the object came from, e.g. "case.txt:7" (named in placement errors); not compared
    source: str | None = field(default=None, compare=False)
    # a random drop keeps this x, y (no search for a low start, no pull into the drop area):
    # the objects a ``samplers.BorderDrop`` puts at the workspace border
    keep_xy: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"unknown object shape {self.shape!r}; choose one of "
                             f"{sorted(SHAPES)}")
        for name, value in (("color", self.color), ("position", self.position),
                            ("euler", self.euler)):
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"ObjectSpec.{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        if not all(0.0 <= c <= 1.0 for c in self.color):
            raise ValueError(f"ObjectSpec.color must lie in [0, 1] (RGB), got {self.color}")

    @property
    def info(self) -> ShapeInfo:
        return SHAPES[self.shape]

    @property
    def rotation(self) -> np.ndarray:
        return euler_to_matrix(self.euler)

    @property
    def quat(self) -> np.ndarray:
        """MuJoCo quaternion (w, x, y, z) of the orientation."""
        return euler_to_quat(self.euler)

    @property
    def pose(self) -> np.ndarray:
        """4x4 pose of the object frame in the base frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T

    def with_pose(self, T: np.ndarray) -> ObjectSpec:
        """The same object at pose ``T`` (4x4)."""
        T = np.asarray(T, dtype=np.float64)
        return ObjectSpec(self.shape, self.color, tuple(T[:3, 3]), matrix_to_euler(T[:3, :3]),
                          self.source)


def random_color(rng: np.random.Generator) -> tuple[float, float, float]:
    """A palette colour (VPG's Tableau-10), chosen with ``rng``."""
    return PALETTE[int(rng.integers(len(PALETTE)))]

