"""RGB-D frame -> orthographic colour and height maps of the workspace (paper section 3.4.1).

Every pixel with a known depth is back-projected into the base frame (``pointcloud``) and dropped
straight down onto the workspace grid of ``pushgrasp.workspace.Workspace``: row follows y, column
follows x, cell (row, col) covers ``[x_min + col*res, x_min + (col+1)*res) x [y_min + row*res,
...)``. For each cell the highest point wins, for height and colour alike. Points outside the
box, or more than ``workspace.z_max`` above the table, are dropped; points below the table count
as height 0 (heights are clipped at 0).

Aggregation is one ``np.maximum.at`` over the cell index on a key that packs each point's height
above its pixel index, so the maximum gives both the height and the pixel whose colour wins,
with no sort by height as in VPG (timings: docs/PERFORMANCE_NOTES.md).

Empty cells (no point landed there: occlusion shadows behind objects, the far side of tall
objects, missing depth) are filled by ``fill``:

- ``"zero"``: height 0 and black, as VPG does.
- ``"nearest"``: copy height and colour of the nearest observed cell.
- ``"border_min"``: each connected hole takes the lowest height found on its border, with that
  cell's colour. An occlusion shadow behind an object touches the table (or a lower object) on
  its far side, which is what lies in the shadow; a patch of missing depth inside a surface, or a
  sampling gap where the camera's pixels are sparser than the grid (far oblique surfaces), is
  enclosed by that surface and takes its height.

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

FILL_MODES = ("zero", "nearest", "border_min")
DEFAULT_FILL = HeightmapConfig.fill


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
) -> Heightmaps:
    """Colour and height maps of ``workspace`` from one RGB-D ``frame`` (uses ``frame.T_base_cam``).

    ``fill``: how cells that no point reached are filled, one of ``FILL_MODES``.
    """
    if fill not in FILL_MODES:
        raise ValueError(f"heightmap fill={fill!r} is unknown; choose one of {FILL_MODES}")
    T = check_pose(frame.T_base_cam, "frame.T_base_cam")
    rows, cols = workspace.shape
    rays = base_rays(frame.intrinsics, T[:3, :3])
    d = frame.depth.reshape(-1)
    inv = np.float32(1.0 / workspace.resolution)
    tx, ty, tz = (np.float32(v) for v in T[:3, 3])

    # Grid coordinates shifted by +1, so truncation towards zero is a floor on the grid and
    # anything left of it lands on -1 after the shift back: one unsigned compare per axis then
    # rejects both sides (NaN and inf become INT_MIN, rejected too).
    one = np.float32(1.0)
    gx = d * rays[0]
    gx += tx - np.float32(workspace.x_min)
    gx *= inv
    gx += one
    gy = d * rays[1]
    gy += ty - np.float32(workspace.y_min)
    gy *= inv
    gy += one
    h = d * rays[2]
    h += tz - np.float32(workspace.z_table)
    with np.errstate(invalid="ignore"):
        ix = gx.astype(np.int32)
        iy = gy.astype(np.int32)
        ix -= 1
        iy -= 1
        keep = ix.view(np.uint32) < cols
        keep &= iy.view(np.uint32) < rows
        keep &= d > 0
        keep &= h <= np.float32(workspace.z_max)
    idx = np.flatnonzero(keep)
    cell = iy[idx]
    cell *= cols
    cell += ix[idx]
    hk = np.maximum(h[idx], np.float32(0.0))

    # Highest point per cell, and which pixel it came from, in one np.maximum.at: the key packs
    # the height's float32 bits (order-preserving for heights >= 0) above the pixel index.
    key = (hk.view(np.int32) & np.int32(0x7FFFFFFF)).astype(np.int64)
    key <<= 32
    key |= idx
    best = np.full(rows * cols, -1, dtype=np.int64)
    np.maximum.at(best, cell, key)
    valid = best >= 0
    height = (best >> 32).astype(np.int32).view(np.float32)
    height[~valid] = 0.0
    source = np.where(valid, best & 0xFFFFFFFF, 0)
    color = np.take(frame.color.reshape(-1, 3), source, axis=0)
    color[~valid] = 0
    hm = Heightmaps(
        color=color.reshape(rows, cols, 3),
        height=height.reshape(rows, cols),
        valid=valid.reshape(rows, cols),
        fill=fill,
    )
    if fill != "zero" and not hm.valid.all():
        fill_holes(hm, fill)
    return hm


def fill_holes(hm: Heightmaps, mode: str) -> Heightmaps:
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
        _, cv_labels = cv2.distanceTransformWithLabels(
            holes, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
        )
        labels = np.asarray(cv_labels, dtype=np.int32)  # OpenCV's CV_32S labels: no copy
        src_r, src_c = np.nonzero(hm.valid)  # label k (1-based) is the k-th zero pixel, row-major
        hr, hc = np.nonzero(~hm.valid)
        k = labels[hr, hc] - 1
        hm.height[hr, hc] = hm.height[src_r[k], src_c[k]]
        hm.color[hr, hc] = hm.color[src_r[k], src_c[k]]
        return hm
    if mode == "border_min":
        n, cv_labels = cv2.connectedComponents(holes, connectivity=4)
        labels = np.asarray(cv_labels, dtype=np.int32)  # OpenCV's CV_32S labels: no copy
        # Border cells: observed cells next to a hole; dilating the label image names the hole
        # (a border cell between two holes serves the higher label only: each hole has others).
        grown = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8))
        br, bc = np.nonzero(hm.valid & (grown > 0))
        blab = grown[br, bc].astype(np.int64)
        bh = hm.height[br, bc]
        order = np.lexsort((bh, blab))  # grouped by hole, lowest border height first
        first = np.ones(order.size, dtype=bool)
        first[1:] = blab[order][1:] != blab[order][:-1]
        pick = order[first]
        fill_h = np.zeros(n, dtype=np.float32)
        fill_c = np.zeros((n, 3), dtype=np.uint8)
        fill_h[blab[pick]] = bh[pick]
        fill_c[blab[pick]] = hm.color[br[pick], bc[pick]]
        hr, hc = np.nonzero(~hm.valid)
        lab = labels[hr, hc]
        hm.height[hr, hc] = fill_h[lab]
        hm.color[hr, hc] = fill_c[lab]
        return hm
    raise ValueError(f"heightmap fill={mode!r} is unknown; choose one of {FILL_MODES}")
