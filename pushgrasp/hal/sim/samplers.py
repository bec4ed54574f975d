"""Scene samplers: how a scene reset arranges its objects, as objects handed to
``Scene.reset`` (after robosuite's placement samplers), each validated once where it is built.

* ``RandomDrop``: VPG's drop, random objects above the workspace, dropped together;
* ``BorderDrop``: the same with a share of them at the workspace border (a training option);
* ``PackedGrid``: clusters of blocks packed 2 mm apart, placed at rest (a training option);
* ``TestCase``: exactly the given objects (a test-case file's), placed and checked.

Each draws its ``ObjectSpec`` list with the generator it is handed (``draw(rng, workspace)``), in
a fixed order, so a seed gives the same scene; ``dropped`` says the scene drops the objects into
place (and drops again those that bounce out), ``checked`` that an overlap or a settle that never
ends is the arrangement's fault (``testcases.TestCaseError``). ``resized(n)`` is the same sampler
for ``n`` objects (a test case: itself), ``placing(objects)`` a test case of ``objects``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Self

import numpy as np

from pushgrasp.hal.sim.objects import ObjectSpec, random_color
from pushgrasp.hal.sim.rotations import random_euler
from pushgrasp.hal.sim.shapes import SHAPES, TRAINING_SHAPES
from pushgrasp.workspace import Workspace


def _checked_count(n: int) -> int:
    if int(n) != n or n < 0:
        raise ValueError(f"n_objects must be a whole number >= 0 (objects per scene), got {n}")
    return int(n)


def _checked_shapes(shapes: Sequence[str], what: str) -> tuple[str, ...]:
    """``shapes`` as a tuple; refuse an empty set or a shape the library lacks, naming it."""
    shapes = tuple(shapes)
    if not shapes:
        raise ValueError(f"{what} objects need at least one shape to draw from")
    for s in shapes:
        if s not in SHAPES:
            raise ValueError(f"unknown object shape {s!r}; choose from {sorted(SHAPES)}")
    return shapes


class _Random:
    """What every random sampler shares: no fixed objects, a count that can change."""

    n_objects: int

    @property
    def objects(self) -> tuple[ObjectSpec, ...] | None:
        return None

    @property
    def checked(self) -> bool:
        return False

    def resized(self, n_objects: int) -> Self:
        """The same sampler drawing ``n_objects`` objects."""
        return dataclasses.replace(self, n_objects=n_objects)  # type: ignore

    def placing(self, objects: Sequence[ObjectSpec]) -> TestCase:
        """A test case of exactly ``objects``."""
        return TestCase(tuple(objects))


@dataclass(frozen=True)
class RandomDrop(_Random):
    """``n_objects`` random objects above the workspace, dropped together (VPG's drop).

    Shapes are drawn uniformly from ``shapes``, colours from the palette, orientations uniformly
    (``resting``, or a shape marked ``upright``: its resting pose, the identity, turned by a
    uniform yaw). As in VPG, x, y are uniform in the workspace shrunk by ``margin`` on every
    side. Objects are stacked in layers ``layer_height`` apart starting ``drop_height`` above the
    table; inside a layer the bounding spheres do not overlap, so nothing starts in penetration.
    """

    n_objects: int
    shapes: tuple[str, ...] = TRAINING_SHAPES
    resting: bool = False
    margin: float = 0.10
    drop_height: float = 0.08
    layer_height: float = 0.11

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_objects", _checked_count(self.n_objects))
        object.__setattr__(self, "shapes", _checked_shapes(self.shapes, "random"))

    @property
    def dropped(self) -> bool:
        return True

    def draw(self, rng: np.random.Generator, workspace: Workspace | None = None
             ) -> list[ObjectSpec]:
        """The objects, ready to be dropped (see the class doc)."""
        return self._draw(rng, workspace or Workspace(), 0.0, 0.03)

    def _draw(self, rng: np.random.Generator, ws: Workspace, border_share: float,
              border_band: float) -> list[ObjectSpec]:
        n, shapes, resting = self.n_objects, self.shapes, self.resting
        n_central = n - int(round(border_share * n))
        margin = self.margin
        x_lo, x_hi = ws.x_min + margin, ws.x_max - margin
        y_lo, y_hi = ws.y_min + margin, ws.y_max - margin
        if x_hi <= x_lo or y_hi <= y_lo:
            raise ValueError(f"drop margin {margin} m leaves no room in workspace {ws}")
        specs: list[ObjectSpec] = []
        layer: list[tuple[float, float, float]] = []  # (x, y, radius) of the current layer
        z_layer = ws.z_table + self.drop_height
        for k in range(n):
            shape = shapes[int(rng.integers(len(shapes)))]
            r = SHAPES[shape].bounding_radius
            at_border = k >= n_central
            for _attempt in range(30):
                x, y = (_border_xy(rng, ws, border_band) if at_border
                        else (rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi)))
                if all((x - a) ** 2 + (y - b) ** 2 > (r + rb) ** 2 for a, b, rb in layer):
                    break
            else:  # layer full: start the next one above
                z_layer += self.layer_height
                layer = []
            layer.append((x, y, r))
            upright = resting or SHAPES[shape].upright
            euler = ((0.0, 0.0, float(rng.uniform(-math.pi, math.pi))) if upright
                     else random_euler(rng))
            specs.append(ObjectSpec(shape, random_color(rng), (x, y, z_layer), euler,
                                    keep_xy=at_border))
        return specs


@dataclass(frozen=True, kw_only=True)
class BorderDrop(RandomDrop):
    """``RandomDrop`` with the last ``round(border_share * n_objects)`` objects starting with
    their centre within ``border_band`` m of the workspace edge instead (a side drawn uniformly,
    uniform along it and across the band); they keep that x, y in the drop
    (``ObjectSpec.keep_xy``), so clutter at the border, where evaluation loses objects, is seen.
    A training option (``scenario.border_share``; 0 is VPG's drop)."""

    border_share: float
    border_band: float = 0.03

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.border_share <= 1.0:
            raise ValueError(f"border_share must be in [0, 1] (the share of objects dropped at "
                             f"the workspace border), got {self.border_share}")
        if not 0.0 < self.border_band <= 0.1:
            raise ValueError(f"border_band must be in (0, 0.1] m (how far inside the workspace "
                             f"edge a border object's centre starts), got {self.border_band}")

    def draw(self, rng: np.random.Generator, workspace: Workspace | None = None
             ) -> list[ObjectSpec]:
        """The objects, ready to be dropped, the border ones last."""
        return self._draw(rng, workspace or Workspace(), float(self.border_share),
                          float(self.border_band))


# grid shapes (rows, columns) a packed cluster is drawn from, uniformly among those that fit
PACKED_GRIDS: tuple[tuple[int, int], ...] = ((1, 1), (1, 2), (2, 1), (2, 2), (1, 3), (3, 1),
                                             (2, 3), (3, 2), (3, 3))


@dataclass(frozen=True)
class PackedGrid(_Random):
    """``n_objects`` blocks packed ``gap`` apart in clusters: a scene that calls for pushes.

    A training layout of this project (``scenario.layout=packed``; not VPG's drop, after which
    about a third of the blocks touch another). Each cluster is a grid of one shape, drawn
    uniformly from ``shapes``, at its resting pose (every block's identity pose), its cells
    the shape's footprint plus ``gap``; its ``(rows, columns)`` uniform among ``PACKED_GRIDS``
    that need at most the objects left and span at most ``max_side`` each way (a 1 x 1 cluster
    is an isolated object), turned by a uniform yaw and centred uniformly where its rectangle
    lies ``margin`` inside the workspace and ``cluster_gap`` from every earlier cluster's. The
    objects start 1 mm above the table at exact poses: the scene places them, it does not drop
    them. A cluster with no room in ``tries`` draws is drawn again one row or column smaller;
    a single object with no room starts a new layout, and 20 such layouts raise ``ValueError``
    (too many objects for the workspace)."""

    n_objects: int
    shapes: tuple[str, ...] = TRAINING_SHAPES
    gap: float = 0.002
    margin: float = 0.05
    cluster_gap: float = 0.01
    max_side: float = 0.16
    tries: int = 200

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_objects", _checked_count(self.n_objects))
        object.__setattr__(self, "shapes", _checked_shapes(self.shapes, "packed"))
        if not 0.0 <= self.gap <= 0.02:
            raise ValueError(f"packed gap must be in [0, 0.02] m (between neighbours of a "
                             f"cluster), got {self.gap}")

    @property
    def dropped(self) -> bool:
        return False

    def draw(self, rng: np.random.Generator, workspace: Workspace | None = None
             ) -> list[ObjectSpec]:
        """The objects at their packed poses (see the class doc)."""
        n, ws, shapes, gap, margin = (self.n_objects, workspace or Workspace(), self.shapes,
                                      self.gap, self.margin)
        cluster_gap, max_side, tries = self.cluster_gap, self.max_side, self.tries
        for _layout in range(20):
            specs = _packed_layout(n, rng, ws, shapes, gap, margin, cluster_gap, max_side, tries)
            if specs is not None:
                return specs
        raise ValueError(f"no room for {n} packed objects in workspace {ws} (margin {margin} m) "
                         f"in 20 layouts: ask for fewer objects")


@dataclass(frozen=True)
class TestCase:
    """Exactly ``objects`` (e.g. ``testcases.load_testcase``'s), placed at their poses and
    settled; an overlap past ``scene.max_overlap`` or a settle that never ends raises
    ``TestCaseError`` naming the objects. ``name``: where the case came from, for messages."""

    __test__ = False  # not a pytest test class

    objects: tuple[ObjectSpec, ...]
    name: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        objects = tuple(self.objects)
        for i, o in enumerate(objects):
            if not isinstance(o, ObjectSpec):
                raise TypeError(f"test case object {i} must be an ObjectSpec, got "
                                f"{type(o).__name__}")
        object.__setattr__(self, "objects", objects)

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    @property
    def dropped(self) -> bool:
        return False

    @property
    def checked(self) -> bool:
        return True

    def draw(self, rng: np.random.Generator | None = None, workspace: Workspace | None = None
             ) -> list[ObjectSpec]:
        """The case's objects (nothing is drawn)."""
        return list(self.objects)

    def resized(self, n_objects: int) -> TestCase:
        """The case decides its objects: itself."""
        return self

    def placing(self, objects: Sequence[ObjectSpec]) -> TestCase:
        """The same case with ``objects`` instead (e.g. moved a little between runs)."""
        return dataclasses.replace(self, objects=tuple(objects))


def _packed_layout(n: int, rng: np.random.Generator, ws: Workspace, shapes: Sequence[str],
                   gap: float, margin: float, cluster_gap: float, max_side: float,
                   tries: int) -> list[ObjectSpec] | None:
    """One draw of ``PackedGrid.draw``; None where a single object finds no room."""
    specs: list[ObjectSpec] = []
    clusters: list[np.ndarray] = []  # corners (4, 2) of each cluster's rectangle
    while len(specs) < n:
        shape = SHAPES[shapes[int(rng.integers(len(shapes)))]]
        pitch = (2.0 * shape.half_extents[0] + gap, 2.0 * shape.half_extents[1] + gap)
        left = n - len(specs)
        grids = [g for g in PACKED_GRIDS if g[0] * g[1] <= left and
                 (g[0] == 1 or g[0] * pitch[0] <= max_side) and
                 (g[1] == 1 or g[1] * pitch[1] <= max_side)]
        rows, cols = grids[int(rng.integers(len(grids)))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        while True:
            half = (0.5 * rows * pitch[0], 0.5 * cols * pitch[1])
            corners = _free_cluster(rng, ws, half, yaw, margin, cluster_gap, clusters, tries)
            if corners is not None:
                break
            if rows == cols == 1:
                return None
            rows, cols = (rows - 1, cols) if rows >= cols else (rows, cols - 1)
        clusters.append(corners)
        centre = corners.mean(axis=0)
        c, s_ = math.cos(yaw), math.sin(yaw)
        z = ws.z_table + shape.half_extents[2] + 0.001
        for i in range(rows):
            for j in range(cols):
                u = (i - 0.5 * (rows - 1)) * pitch[0]
                v = (j - 0.5 * (cols - 1)) * pitch[1]
                xy = (float(centre[0] + c * u - s_ * v), float(centre[1] + s_ * u + c * v))
                specs.append(ObjectSpec(shape.name, random_color(rng), (*xy, z), (0.0, 0.0, yaw)))
    return specs


def _free_cluster(rng: np.random.Generator, ws: Workspace, half: tuple[float, float], yaw: float,
                  margin: float, cluster_gap: float, clusters: Sequence[np.ndarray],
                  tries: int) -> np.ndarray | None:
    """The corners of a rectangle of half sides ``half`` turned by ``yaw``, centred uniformly
    where it lies ``margin`` inside the workspace and ``cluster_gap`` from every rectangle of
    ``clusters`` (separating axes); None after ``tries`` draws."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-half[0], -half[1]], [half[0], -half[1]], [half[0], half[1]],
                      [-half[0], half[1]]])
    offsets = local @ np.array([[c, s], [-s, c]])
    ext = np.abs(offsets).max(axis=0)
    x_lo, x_hi = ws.x_min + margin + ext[0], ws.x_max - margin - ext[0]
    y_lo, y_hi = ws.y_min + margin + ext[1], ws.y_max - margin - ext[1]
    if x_hi < x_lo or y_hi < y_lo:
        return None
    for _ in range(tries):
        corners = offsets + (rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi))
        if all(_rectangles_apart(corners, other, cluster_gap) for other in clusters):
            return corners
    return None


def _rectangles_apart(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Whether two rectangles (corners (4, 2), in order) are at least ``gap`` apart along one
    of their four edge normals (the separating axis theorem)."""
    for rect in (a, b):
        for k in range(2):
            edge = rect[k + 1] - rect[k]
            normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb = a @ normal, b @ normal
            if pa.min() >= pb.max() + gap or pb.min() >= pa.max() + gap:
                return True
    return False


def _border_xy(rng: np.random.Generator, ws: Workspace, band: float) -> tuple[float, float]:
    """A point whose distance to the nearest workspace edge is uniform in [0, band]."""
    side = int(rng.integers(4))
    along = rng.uniform(0.0, 1.0)
    inset = rng.uniform(0.0, band)
    if side < 2:  # the x_min / x_max edge, anywhere along y
        x = ws.x_min + inset if side == 0 else ws.x_max - inset
        return x, ws.y_min + along * (ws.y_max - ws.y_min)
    y = ws.y_min + inset if side == 2 else ws.y_max - inset
    return ws.x_min + along * (ws.x_max - ws.x_min), y
