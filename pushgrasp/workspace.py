"""The tabletop workspace: a box in the robot base frame and its heightmap pixel grid.

Convention (docs/ARCHITECTURE.md): 0.448 m x 0.448 m at 0.002 m/pixel -> 224 x 224; row index
follows y, column index follows x; heights are metres above the table surface. Pixel (row, col)
covers ``[x_min + col*res, x_min + (col+1)*res) x [y_min + row*res, y_min + (row+1)*res)``, and its
centre is the point a primitive acts on.

The default box is VPG's (robot base on the table, workspace in front of it along -x), so test
cases written for VPG land in the same place.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Workspace:
    x_min: float = -0.724
    x_max: float = -0.276
    y_min: float = -0.224
    y_max: float = 0.224
    z_table: float = 0.0  # table surface height in the base frame
    z_max: float = 0.30  # points higher than this above the table are dropped (workspace ceiling)
    resolution: float = 0.002  # metres per heightmap pixel

    def __post_init__(self) -> None:
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise ValueError(f"workspace limits are empty: x [{self.x_min}, {self.x_max}], "
                             f"y [{self.y_min}, {self.y_max}]")
        if self.resolution <= 0:
            raise ValueError(f"workspace.resolution must be > 0 m/pixel, got {self.resolution}")
        if self.z_max <= 0:
            raise ValueError(f"workspace.z_max must be > 0 m above the table, got {self.z_max}")

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the heightmap grid."""
        return (int(round((self.y_max - self.y_min) / self.resolution)),
                int(round((self.x_max - self.x_min) / self.resolution)))

    def pixel_to_xy(self, row: float, col: float) -> tuple[float, float]:
        """Base-frame (x, y) of the centre of heightmap pixel (row, col)."""
        return (self.x_min + (col + 0.5) * self.resolution,
                self.y_min + (row + 0.5) * self.resolution)

    def xy_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the pixel containing base-frame point (x, y) (may lie outside the grid)."""
        return (int(np.floor((y - self.y_min) / self.resolution)),
                int(np.floor((x - self.x_min) / self.resolution)))

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """True if (x, y) lies inside the box shrunk by ``margin`` metres on every side."""
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)

    def grown(self, pixels: int) -> Workspace:
        """The same box grown by ``pixels`` heightmap pixels on every side (``pixels >= 0``): the
        area a heightmap with a view margin covers (``workcell.view_margin_pixels``)."""
        if isinstance(pixels, bool) or int(pixels) != pixels or pixels < 0:
            raise ValueError(f"a workspace grows by a whole number of pixels >= 0, got {pixels!r}")
        d = int(pixels) * self.resolution
        return replace(self, x_min=self.x_min - d, x_max=self.x_max + d, y_min=self.y_min - d,
                       y_max=self.y_max + d)

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x_min + self.x_max), 0.5 * (self.y_min + self.y_max))
