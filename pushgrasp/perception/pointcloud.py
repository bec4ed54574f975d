"""Back-projection of a pinhole depth image into a point cloud in the robot base frame, the
first step of the heightmaps of paper section 3.4.1.

Pixel convention (OpenCV): pixel (row v, column u) has its centre at image coordinates (u, v), so
its viewing ray in the OpenCV camera frame (x right, y down, z forward) is
``((u - cx) / fx, (v - cy) / fy, 1)``, and a depth ``z`` (metres along the optical axis) gives the
point ``z * ray``. Depths that are 0, negative or not finite are "unknown" and produce no point.

The per-pixel rays, and their rotation into the base frame, are cached per (intrinsics, pose):
a fixed camera pays for them once, after which one 640 x 480 frame costs a few array operations.
"""

from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache

import numpy as np

from pushgrasp.hal.camera_pose import check_rigid
from pushgrasp.hal.interfaces import CameraIntrinsics

__all__ = ["backproject", "camera_rays", "base_rays", "project", "check_pose"]


check_pose = check_rigid  # one validation of T_base_cam for every room


@lru_cache(maxsize=8)
def camera_rays(intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H*W, 3) float64 rays of every pixel (row-major), scaled so that their z component is 1."""
    u = (np.arange(intrinsics.width, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    uu, vv = np.meshgrid(u, v)
    rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)
    rays.setflags(write=False)
    return rays


_BASE_RAYS: OrderedDict = OrderedDict()
_BASE_RAYS_MAX = 4


def base_rays(intrinsics: CameraIntrinsics, R_base_cam: np.ndarray) -> np.ndarray:
    """(3, H*W) float32 pixel rays rotated into the base frame (z-in-camera = 1), cached.

    A base-frame point is then ``depth * base_rays + t_base_cam`` per component.
    """
    R = np.ascontiguousarray(R_base_cam, dtype=np.float64)
    key = (intrinsics, R.tobytes())
    hit = _BASE_RAYS.get(key)
    if hit is not None:
        _BASE_RAYS.move_to_end(key)
        return hit
    rays = np.ascontiguousarray((camera_rays(intrinsics) @ R.T).T, dtype=np.float32)
    rays.setflags(write=False)
    _BASE_RAYS[key] = rays
    if len(_BASE_RAYS) > _BASE_RAYS_MAX:
        _BASE_RAYS.popitem(last=False)
    return rays


def backproject(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_base_cam: np.ndarray,
    *,
    return_index: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) float64 in the base frame of every pixel with a known depth.

    ``depth``: (H, W) metres along the optical axis (0 / NaN = unknown). With
    ``return_index=True`` also returns the flat (row-major) pixel index of each point, so colours
    can be gathered with ``color.reshape(-1, 3)[index]``.
    """
    depth = np.asarray(depth)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"depth image is {depth.shape} but the intrinsics are for "
            f"{intrinsics.height} x {intrinsics.width}; align depth to the colour camera first"
        )
    T = check_pose(T_base_cam)
    d = depth.reshape(-1).astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        index = np.flatnonzero(np.isfinite(d) & (d > 0))
    p_cam = camera_rays(intrinsics)[index] * d[index, None]
    points = p_cam @ T[:3, :3].T + T[:3, 3]
    return (points, index) if return_index else points


def project(points_base: np.ndarray, intrinsics: CameraIntrinsics, T_base_cam: np.ndarray):
    """Pixel coordinates (N, 2) as (u, v) and depths (N,) of base-frame points (inverse of
    ``backproject``)."""
    T = check_pose(T_base_cam)
    p = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
    p_cam = (p - T[:3, 3]) @ T[:3, :3]
    z = p_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * p_cam[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * p_cam[:, 1] / z + intrinsics.cy
    return np.stack([u, v], axis=1), z
