"""A scripted workcell of synthetic heightmaps, for the learner's tests and benchmarks.

It honours the ``pushgrasp.workcell`` contract (``observe``, ``execute``, ``objects_left``,
``needs_reset``, ``reset``, ``workspace``) without a simulator: the scene is a set of
axis-aligned square blocks drawn into colour and height maps. A grasp succeeds when the pixel is
on a block (the block is removed); a push moves the block under (or within 8 pixels of) the
pixel by ``push_pixels`` along the push direction, and a block pushed off the map is "out of the
workspace". Everything is seeded and deterministic. It is no model of physics: it gives the
learning loop real, state-dependent rewards, not realistic ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pushgrasp.perception.heightmap import Heightmaps
from pushgrasp.workcell import RESET_EMPTY, RESET_OUT, Action, Outcome
from pushgrasp.workspace import Workspace


@dataclass
class Block:
    row: float
    col: float
    half: int
    height: float
    color: tuple[int, int, int]


class SyntheticWorkcell:
    """Square blocks on a ``size`` x ``size`` heightmap (2 mm pixels)."""

    def __init__(self, size: int = 224, n_objects: int = 4, seed: int = 0,
                 push_pixels: int = 20, block_half: int = 6) -> None:
        self.size, self.n_objects = size, n_objects
        self.push_pixels, self.block_half = push_pixels, block_half
        self.workspace = Workspace(x_min=0.0, x_max=size * 0.002, y_min=0.0, y_max=size * 0.002)
        self.rng = np.random.default_rng(seed)
        self.blocks: list[Block] = []
        self.out = False
        self.actions = 0
        self.reset(n_objects)

    def reset(self, n_objects: int | None = None) -> None:
        n = self.n_objects if n_objects is None else n_objects
        m = self.block_half + 2
        self.blocks = [Block(float(self.rng.integers(m, self.size - m)),
                             float(self.rng.integers(m, self.size - m)), self.block_half,
                             float(self.rng.uniform(0.02, 0.05)),
                             _rgb(self.rng.integers(60, 255, size=3)))
                       for _ in range(n)]
        self.out = False

    def observe(self) -> Heightmaps:
        color = np.full((self.size, self.size, 3), 40, np.uint8)
        height = np.zeros((self.size, self.size), np.float32)
        for b in self.blocks:
            r0, c0 = int(round(b.row)) - b.half, int(round(b.col)) - b.half
            rs = slice(max(r0, 0), max(min(r0 + 2 * b.half + 1, self.size), 0))
            cs = slice(max(c0, 0), max(min(c0 + 2 * b.half + 1, self.size), 0))
            height[rs, cs] = np.maximum(height[rs, cs], b.height)
            color[rs, cs] = b.color
        return Heightmaps(color=color, height=height, valid=np.ones_like(height, bool))

    def _block_at(self, row: int, col: int, reach: int = 0) -> Block | None:
        for b in self.blocks:
            if abs(b.row - row) <= b.half + reach and abs(b.col - col) <= b.half + reach:
                return b
        return None

    def execute(self, action: Action, heightmaps: Heightmaps) -> Outcome:
        self.actions += 1
        theta = action.theta
        pos = (*self.workspace.pixel_to_xy(action.row, action.col), 0.0)
        success = False
        if action.primitive == "grasp":
            b = self._block_at(action.row, action.col)
            if b is not None:
                self.blocks.remove(b)
                success = True
        else:
            b = self._block_at(action.row, action.col, reach=8)
            if b is not None:
                b.col += self.push_pixels * math.cos(theta)
                b.row += self.push_pixels * math.sin(theta)
                if not (0 <= b.row < self.size and 0 <= b.col < self.size):
                    self.out = True
        return Outcome(action, pos, theta, True, success, 0.0, None)

    def objects_left(self) -> int:
        return sum(0 <= b.row < self.size and 0 <= b.col < self.size for b in self.blocks)

    def needs_reset(self) -> str | None:
        if self.out:
            return RESET_OUT
        return RESET_EMPTY if not self.blocks else None


def _rgb(values: np.ndarray) -> tuple[int, int, int]:
    """An (r, g, b) colour from three drawn integers."""
    r, g, b = (int(v) for v in values)
    return (r, g, b)
