"""RGB-D frame -> orthographic colour and height maps of the workspace (paper section 3.4.1).

Every pixel with a known depth is back-projected into the base frame (``pointcloud``) and dropped
straight down onto the workspace grid of ``pushgrasp.workspace.Workspace``: row follows y, column
follows x, cell (row, col) covers ``[x_min + col*res, x_min + (col+1)*res) x [y_min + row*res,
...)``. For each cell the highest point wins, for height and colour alike. Points outside the
box, or more than ``workspace.z_max`` above the table, are dropped; points below the table count
as height 0 (heights are clipped at 0).

Aggregation is ``np.maximum.at`` over the cell index (about 1 ms for 300 k points with numpy 2.x,
10x faster than sorting by height as VPG does), then one gather for the colour of each cell's
winning point; a 640 x 480 frame takes about 3 ms.

Empty cells (no point landed there: occlusion shadows behind objects, the far side of tall
objects, missing depth) are filled by ``fill``:

- ``"zero"``: height 0 and black, as VPG does.
- ``"nearest"``: copy height and colour of the nearest observed cell.
- ``"border"``: each connected hole is filled from the observed cells on its border, with that
  cell's colour. A small hole (at most ``small_hole`` cells: a sampling gap where the camera's
  pixels are sparser than the grid, on oblique far surfaces) takes the border's median height.
  A larger hole takes the border's lowest height: an occlusion shadow behind an object touches
  the table (or a lower object) on its far side, which is what lies in the shadow, and a patch of
  missing depth inside a surface is enclosed by that surface, so it takes the surface's height.

The default (``HeightmapConfig.fill``) was chosen by measurement against the simulator's true
heights; see ``HeightmapConfig``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pushgrasp.hal.interfaces import RGBDFrame
from pushgrasp.perception.config import HeightmapConfig
from pushgrasp.perception.pointcloud import base_rays, check_pose
from pushgrasp.workspace import Workspace

__all__ = ["Heightmaps", "heightmaps", "FILL_MODES", "fill_holes"]

FILL_MODES = ("zero", "nearest", "border")
DEFAULT_FILL = HeightmapConfig.fill
DEFAULT_SMALL_HOLE = HeightmapConfig.small_hole


@dataclass
class Heightmaps:
    """Orthographic maps of the workspace.

    ``color``: (rows, cols, 3) uint8 RGB; ``height``: (rows, cols) float32 metres above the table,
    >= 0; ``valid``: (rows, cols) bool, True where a point was observed (False cells were filled
    by ``fill``).
    """

    color: np.ndarray
    height: np.ndarray
    valid: np.ndarray
    fill: str = "zero"

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape  # type: ignore[return-value]


def heightmaps(
    frame: RGBDFrame,
    workspace: Workspace,
    fill: str = DEFAULT_FILL,
    small_hole: int = DEFAULT_SMALL_HOLE,
) -> Heightmaps:
    """Colour and height maps of ``workspace`` from one RGB-D ``frame`` (uses ``frame.T_base_cam``).

    ``fill``: how cells that no point reached are filled, one of ``FILL_MODES``; ``small_hole``:
    the largest hole (cells) that ``fill="border"`` treats as a sampling gap.
    """
    if fill not in FILL_MODES:
        raise ValueError(f"heightmap fill={fill!r} is unknown; choose one of {FILL_MODES}")
    T = check_pose(frame.T_base_cam, "frame.T_base_cam")
    rows, cols = workspace.shape
    rays = base_rays(frame.intrinsics, T[:3, :3])
    d = frame.depth.reshape(-1)
    inv = np.float32(1.0 / workspace.resolution)
    tx, ty, tz = (np.float32(v) for v in T[:3, 3])

    # Continuous grid coordinates; NaN depth propagates to NaN and fails every comparison below.
    gx = d * rays[0]
    gx += tx - np.float32(workspace.x_min)
    gx *= inv
    gy = d * rays[1]
    gy += ty - np.float32(workspace.y_min)
    gy *= inv
    h = d * rays[2]
    h += tz - np.float32(workspace.z_table)
    with np.errstate(invalid="ignore"):
        keep = (d > 0) & (gx >= 0) & (gx < cols) & (gy >= 0) & (gy < rows)
        keep &= h <= np.float32(workspace.z_max)
    idx = np.flatnonzero(keep)
    cell = gy[idx].astype(np.int32)
    cell *= cols
    cell += gx[idx].astype(np.int32)
    hk = np.maximum(h[idx], np.float32(0.0))

    height = np.full(rows * cols, -1.0, dtype=np.float32)
    np.maximum.at(height, cell, hk)
    # Colour: the pixel of each cell's winning point (gathering pixel indices first is 3x faster
    # than assigning colour rows directly).
    winner = np.flatnonzero(hk >= height[cell])
    source = np.zeros(rows * cols, dtype=np.int32)
    source[cell[winner]] = idx[winner]
    color = np.take(frame.color.reshape(-1, 3), source, axis=0)

    valid = height >= 0.0
    height[~valid] = 0.0
    color[~valid] = 0
    hm = Heightmaps(
        color=color.reshape(rows, cols, 3),
        height=height.reshape(rows, cols),
        valid=valid.reshape(rows, cols),
        fill=fill,
    )
    if fill != "zero" and not hm.valid.all():
        fill_holes(hm, fill, small_hole)
    return hm


def fill_holes(hm: Heightmaps, mode: str, small_hole: int = DEFAULT_SMALL_HOLE) -> Heightmaps:
    """Fill the cells of ``hm`` where ``valid`` is False, in place (see the module docstring)."""
    if mode == "zero":
        hm.height[~hm.valid] = 0.0
        hm.color[~hm.valid] = 0
        return hm
    if not hm.valid.any():
        return hm  # nothing observed: nothing to fill from
    holes = (~hm.valid).astype(np.uint8)
    if mode == "nearest":
        # Distance transform with labels: each hole gets the label of its nearest observed cell.
        _, labels = cv2.distanceTransformWithLabels(
            holes, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
        )
        src_r, src_c = np.nonzero(hm.valid)  # label k (1-based) is the k-th zero pixel, row-major
        hr, hc = np.nonzero(~hm.valid)
        k = labels[hr, hc] - 1
        hm.height[hr, hc] = hm.height[src_r[k], src_c[k]]
        hm.color[hr, hc] = hm.color[src_r[k], src_c[k]]
        return hm
    if mode == "border":
        n, labels, stats, _ = cv2.connectedComponentsWithStats(holes, connectivity=4)
        # Border cells: observed cells next to a hole; dilating the label image names the hole.
        grown = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8))
        br, bc = np.nonzero(hm.valid & (grown > 0))
        blab = grown[br, bc].astype(np.int64)
        bh = hm.height[br, bc]
        order = np.lexsort((bh, blab))  # grouped by hole, lowest border height first
        counts = np.bincount(blab, minlength=n)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        small = stats[:, cv2.CC_STAT_AREA] <= small_hole
        pick_rank = np.where(small, starts + counts // 2, starts)  # median or lowest
        has_border = counts > 0
        pick = order[np.minimum(pick_rank, max(order.size - 1, 0))]
        fill_h = np.zeros(n, dtype=np.float32)
        fill_c = np.zeros((n, 3), dtype=np.uint8)
        if order.size:
            fill_h[has_border] = bh[pick[has_border]]
            fill_c[has_border] = hm.color[br[pick[has_border]], bc[pick[has_border]]]
        hr, hc = np.nonzero(~hm.valid)
        lab = labels[hr, hc]
        hm.height[hr, hc] = fill_h[lab]
        hm.color[hr, hc] = fill_c[lab]
        return hm
    raise ValueError(f"heightmap fill={mode!r} is unknown; choose one of {FILL_MODES}")
