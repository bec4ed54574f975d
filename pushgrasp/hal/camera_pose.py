"""The camera pose file: where ``pushgrasp-calibrate`` leaves ``T_base_cam`` and the depth scale.

One reader and one writer serve every camera (``hal.sim`` and ``hal.real``) and the calibration
app, so a file written by one is read the same way by the others. Formats read:

- JSON written by ``pushgrasp-calibrate``::

      {"format": "pushgrasp-camera-pose/1", "T_base_cam": [[4 x 4]], "depth_scale": 1.0, ...}

  (a bare 4x4 JSON list is accepted too, with depth scale 1);
- ``.npy`` holding a 4x4 array, and whitespace-separated 4x4 text (VPG's ``camera_pose.txt``),
  both with depth scale 1.

``depth_scale`` multiplies the camera's depth readings: true depth = depth_scale x measured.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from pushgrasp.atomic import atomic_file

POSE_FILE_FORMAT = "pushgrasp-camera-pose/1"


def check_rigid(T: np.ndarray, name: str = "T_base_cam") -> np.ndarray:
    """Return ``T`` as a float64 4x4 rigid transform, or raise naming what is wrong with it."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} contains NaN or inf: {T.tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name} is not a rigid transform: its rotation block is not a proper "
                         "rotation (R^T R != I or det < 0)")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"{name} is not a rigid transform: last row must be [0, 0, 0, 1], "
                         f"got {T[3].tolist()}")
    return T


def load_camera_pose(path: str) -> tuple[np.ndarray, float]:
    """(T_base_cam, depth_scale) from a pose file; errors name the file and the fix."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"camera pose file {path!r} does not exist: run "
                                "pushgrasp-calibrate, or point robot.camera.pose_file at it")
    scale = 1.0
    try:
        if path.endswith(".json"):
            with open(path) as f:
                try:
                    payload = json.load(f)
                except json.JSONDecodeError as exc:
                    raise ValueError(f"not valid JSON: {exc}") from None
            if isinstance(payload, dict):
                if "T_base_cam" not in payload:
                    raise ValueError("no T_base_cam entry")
                T = payload["T_base_cam"]
                scale = float(payload.get("depth_scale", 1.0))
            else:
                T = payload
        elif path.endswith(".npy"):
            T = np.load(path, allow_pickle=False)
        else:
            T = np.loadtxt(path, dtype=np.float64)
        T = np.asarray(T, dtype=np.float64)
    except (ValueError, TypeError, OSError) as exc:  # JSONDecodeError is a ValueError
        raise ValueError(f"camera pose file {path!r} is not a readable 4x4 pose ({exc}); "
                         "rerun pushgrasp-calibrate") from None
    T = check_rigid(T, f"camera pose file {path!r}: T_base_cam")
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"camera pose file {path!r}: depth_scale must be > 0, got {scale}")
    return T, scale


def write_camera_pose(path: str, T_base_cam: np.ndarray, depth_scale: float = 1.0,
                      extra: dict | None = None) -> str:
    """Write the JSON pose file atomically (temporary file in the same folder, then rename);
    an existing file is replaced only by a complete new one. Returns the absolute path."""
    T = check_rigid(T_base_cam, "T_base_cam")
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise ValueError(f"refusing to write a depth scale of {depth_scale}")
    payload = {"format": POSE_FILE_FORMAT, "T_base_cam": T.tolist(),
               "depth_scale": float(depth_scale)}
    payload.update(extra or {})
    path = os.path.abspath(os.fspath(path))
    with atomic_file(path) as f:
        json.dump(payload, f, indent=2)
        f.write("\n")
    return path
