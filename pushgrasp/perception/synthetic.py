"""Exact synthetic RGB-D frames of boxes on a table, by ray casting (an independent oracle).

Every pixel's viewing ray (OpenCV pinhole, pixel centres at integer coordinates, as in
``pointcloud``) is intersected analytically with the table plane and with each box (slab method);
the nearest hit gives depth (along the optical axis) and colour. ``true_heightmap`` gives the
heights a perfect top-down sensor would see at the cell centres. Both are used by the tests and the
benchmark; nothing here depends on the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushgrasp.hal.interfaces import CameraIntrinsics, RGBDFrame
from pushgrasp.perception.pointcloud import check_pose
from pushgrasp.workspace import Workspace

__all__ = ["Box", "render_boxes", "true_heightmap", "look_at"]


@dataclass(frozen=True)
class Box:
    """An upright box: centre (x, y, z) in the base frame, full size (sx, sy, sz), yaw about z."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    color: tuple[int, int, int] = (200, 40, 40)

    @property
    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """T_base_cam of an OpenCV camera at ``eye`` whose optical axis (z) points at ``target``;
    image 'up' (-y) is as close to ``up`` as possible."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along 'up': pick any image x
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def render_boxes(
    intrinsics: CameraIntrinsics,
    T_base_cam: np.ndarray,
    boxes: list[Box],
    table_z: float = 0.0,
    table_color: tuple[int, int, int] = (120, 120, 120),
    depth_noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> RGBDFrame:
    """Ray-cast ``boxes`` standing on the plane z = ``table_z``; rays missing everything get
    depth 0. ``depth_noise``: std (m) of Gaussian noise added to every known depth."""
    T = check_pose(T_base_cam)
    # Rays computed here, not taken from ``pointcloud``, so the oracle stays independent of it.
    # z component 1: the ray parameter of a hit is its depth along the optical axis.
    v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width].astype(np.float64)
    x = ((u - intrinsics.cx) / intrinsics.fx).ravel()
    y = ((v - intrinsics.cy) / intrinsics.fy).ravel()
    rays_c = np.stack([x, y, np.ones(x.size)], axis=1)
    d = rays_c @ T[:3, :3].T
    o = T[:3, 3]
    n = d.shape[0]
    depth = np.full(n, np.inf)
    color = np.zeros((n, 3), dtype=np.uint8)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (table_z - o[2]) / d[:, 2]
    hit = np.isfinite(s) & (s > 0)
    depth[hit] = s[hit]
    color[hit] = table_color
    for box in boxes:
        Rb = box.rotation
        ob = Rb.T @ (o - np.asarray(box.center, dtype=np.float64))
        db = d @ Rb  # rows: Rb^T d
        half = 0.5 * np.asarray(box.size, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - ob) / db
            t2 = (half - ob) / db
        t_near = np.nanmax(np.minimum(t1, t2), axis=1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=1)
        inside_slabs = np.all(np.isfinite(t1) | (np.abs(ob) <= half), axis=1)
        hit = inside_slabs & (t_near <= t_far) & (t_near > 0) & (t_near < depth)
        depth[hit] = t_near[hit]
        color[hit] = box.color
    depth[~np.isfinite(depth)] = 0.0
    if depth_noise > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        known = depth > 0
        depth[known] += rng.normal(0.0, depth_noise, int(known.sum()))
    h, w = intrinsics.height, intrinsics.width
    return RGBDFrame(
        color=color.reshape(h, w, 3),
        depth=depth.reshape(h, w).astype(np.float32),
        intrinsics=intrinsics,
        T_base_cam=T,
    )


def true_heightmap(workspace: Workspace, boxes: list[Box]) -> np.ndarray:
    """(rows, cols) float32 height above the table at each cell centre (max over boxes)."""
    rows, cols = workspace.shape
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    x = workspace.x_min + (cc + 0.5) * workspace.resolution
    y = workspace.y_min + (rr + 0.5) * workspace.resolution
    height = np.zeros((rows, cols), dtype=np.float64)
    for box in boxes:
        c, s = np.cos(box.yaw), np.sin(box.yaw)
        dx, dy = x - box.center[0], y - box.center[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        inside = (np.abs(lx) <= box.size[0] / 2) & (np.abs(ly) <= box.size[1] / 2)
        top = box.center[2] + box.size[2] / 2 - workspace.z_table
        height[inside] = np.maximum(height[inside], top)
    return height.astype(np.float32)


def render_board(
    intrinsics: CameraIntrinsics,
    T_cam_board: np.ndarray,
    inner_corners: tuple[int, int],
    square_size: float,
    margin: float,
    background_depth: float = 1.5,
    supersample: int = 3,
) -> RGBDFrame:
    """An exact frame of a flat checkerboard (``T_cam_board``: board frame in the OpenCV camera
    frame; board centre at its origin, face normal +z towards the camera) in front of a grey
    wall at ``background_depth``. Colour is supersampled; depth is the plane's, per pixel
    centre. The frame's ``T_base_cam`` is the identity (base = camera)."""
    T = check_pose(T_cam_board, "T_cam_board")
    cols, rows = inner_corners
    half_w = (cols + 1) * square_size / 2 + margin
    half_h = (rows + 1) * square_size / 2 + margin
    n_b = T[:3, 2]
    o_b = T[:3, 3]

    def hit(u: np.ndarray, v: np.ndarray):
        d = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                      np.ones_like(u)], axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (o_b @ n_b) / (d @ n_b)
        p = d * s[..., None] - o_b
        x, y = p @ T[:3, 0], p @ T[:3, 1]
        on = (s > 0) & (np.abs(x) <= half_w) & (np.abs(y) <= half_h)
        ix = np.floor(x / square_size + (cols + 1) / 2).astype(int)
        iy = np.floor(y / square_size + (rows + 1) / 2).astype(int)
        in_squares = (ix >= 0) & (ix <= cols) & (iy >= 0) & (iy <= rows)
        black = in_squares & ((ix + iy) % 2 == 0)
        value = np.where(on, np.where(black, 15.0, 235.0), 110.0)
        return value, np.where(on, s, background_depth)

    h, w = intrinsics.height, intrinsics.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    acc = np.zeros((h, w))
    k = int(supersample)
    for i in range(k):
        for j in range(k):
            value, _ = hit(u + (i + 0.5) / k - 0.5, v + (j + 0.5) / k - 0.5)
            acc += value
    _, depth = hit(u, v)
    gray = np.clip(np.round(acc / (k * k)), 0, 255).astype(np.uint8)
    return RGBDFrame(
        color=np.repeat(gray[..., None], 3, axis=2),
        depth=depth.astype(np.float32),
        intrinsics=intrinsics,
        T_base_cam=np.eye(4),
    )
