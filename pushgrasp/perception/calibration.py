"""Camera-to-robot calibration: a checkerboard on the gripper, seen by the fixed RGB-D camera.

The arm carries the board to a 3D grid of positions (``plan_target_poses``), the board's face
turned towards the camera. At each one:

1. OpenCV finds the inner corners (``cv2.findChessboardCornersSB``; the classic detector plus
   ``cornerSubPix`` as fallback), and a homography from the board plane maps the board centre
   to the image (sub-pixel, exact under perspective).
2. Depth at that point: a plane ``z = a u + b v + c`` is fitted (with one round of outlier
   trimming) to the depth patch around the centre and evaluated there: as robust as a median,
   and unbiased on a tilted board. The pixel is back-projected into the camera frame.
3. The same point in the base frame comes from forward kinematics of the measured joints:
   ``fk(q) @ T_tool0_target``.

The camera pose then solves ``p_base = s R p_cam + t`` (Umeyama's similarity; ``s`` is the depth
scale, since scaling every depth scales every back-projected point about the camera centre),
inside RANSAC over 3-point samples with re-fitting on the inliers until the inlier set is stable
(``solve_camera_pose``). The closed form needs no initial guess; the guessed camera position is
used only to aim the board at the camera.

``depth_scale`` is defined so that *true depth = depth_scale x measured depth*: a camera applies
it to its raw depth. Poses where the board is not found, or its depth patch is missing or rough
(an occluder), are skipped with a warning; fewer than ``min_poses`` valid poses raise
``CalibrationError``. The pose file (``write_camera_pose``) is JSON::

    {"format": "pushgrasp-camera-pose/1", "T_base_cam": [[4 x 4]], "depth_scale": 1.0, ...}

written to a temporary file and renamed over the old one, so the old file survives any failure.
"""

from __future__ import annotations

import datetime
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from pushgrasp.hal import camera_pose as hal_camera_pose
from pushgrasp.hal.interfaces import CameraIntrinsics, RGBDFrame
from pushgrasp.kinematics.rotations import rpy_matrix
from pushgrasp.perception.config import (
    CalibrationConfig,
    GridConfig,
    MeasureConfig,
    SolverConfig,
    TargetConfig,
)
from pushgrasp.perception.pointcloud import check_pose

__all__ = [
    "CalibrationError",
    "TargetObservation",
    "CalibrationResult",
    "Correspondence",
    "CalibrationRun",
    "rpy_matrix",
    "target_transform",
    "board_corner_points",
    "detect_target",
    "measure_target",
    "umeyama",
    "solve_camera_pose",
    "plan_target_poses",
    "calibrate",
    "write_camera_pose",
    "load_camera_pose",
    "pose_error",
    "POSE_FILE_FORMAT",
]

POSE_FILE_FORMAT = hal_camera_pose.POSE_FILE_FORMAT


class CalibrationError(RuntimeError):
    """Calibration could not produce a trustworthy camera pose; the message says why and what
    to change."""


# --------------------------------------------------------------------------------------------
# Target geometry
# --------------------------------------------------------------------------------------------


def target_transform(target: TargetConfig) -> np.ndarray:
    """T_tool0_target (4x4) from the mount in the config."""
    if len(target.mount_xyz) != 3 or len(target.mount_rpy) != 3:
        raise ValueError("target.mount_xyz and target.mount_rpy need 3 values each")
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(*map(float, target.mount_rpy))
    T[:3, 3] = np.asarray(target.mount_xyz, dtype=float)
    return T


def _check_target(target: TargetConfig) -> tuple[int, int]:
    if len(target.inner_corners) != 2 or min(target.inner_corners) < 2:
        raise ValueError(f"target.inner_corners must be [cols, rows] with both >= 2, got "
                         f"{list(target.inner_corners)}")
    if target.square_size <= 0:
        raise ValueError(f"target.square_size must be > 0 m, got {target.square_size}")
    cols, rows = (int(v) for v in target.inner_corners)
    return cols, rows


def board_corner_points(target: TargetConfig) -> np.ndarray:
    """(cols*rows, 2) inner-corner positions on the board plane (target frame x, y; metres),
    in OpenCV's row-major order, centred on the board centre."""
    cols, rows = _check_target(target)
    s = float(target.square_size)
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    return np.stack([(i.ravel() - (cols - 1) / 2) * s, (j.ravel() - (rows - 1) / 2) * s], axis=1)


# --------------------------------------------------------------------------------------------
# Measuring the target in one frame
# --------------------------------------------------------------------------------------------


@dataclass
class TargetObservation:
    """The board seen in one frame: its centre pixel (u, v), that point in the camera frame
    (metres, measured depth), and the inner corners found (N, 2)."""

    center_uv: np.ndarray
    p_cam: np.ndarray
    corners: np.ndarray
    patch_rms: float


def detect_target(color: np.ndarray, target: TargetConfig) -> np.ndarray | None:
    """Inner corners (cols*rows, 2) of the board in an RGB image, or None if not found."""
    cols, rows = _check_target(target)
    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY)
    ok, corners = cv2.findChessboardCornersSB(
        gray, (cols, rows), flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
    )
    if not ok:
        ok, corners = cv2.findChessboardCorners(
            gray, (cols, rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not ok:
            return None
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
    return corners.reshape(-1, 2).astype(np.float64)


def board_center_pixel(corners: np.ndarray, target: TargetConfig) -> np.ndarray:
    """(u, v) of the board centre: the homography board plane -> image applied to (0, 0).

    The corner grid is symmetric about the centre, so OpenCV's choice of which corner comes
    first does not matter."""
    H, _ = cv2.findHomography(board_corner_points(target), corners, 0)
    if H is None:
        raise CalibrationError("degenerate corner set: no homography from the board to the image")
    c = H @ np.array([0.0, 0.0, 1.0])
    return c[:2] / c[2]


def _patch_depth(depth: np.ndarray, uv: np.ndarray, cfg: MeasureConfig) -> tuple[float, float]:
    """(depth at uv, rms of the fit) from a plane z = a u + b v + c fitted to the patch; NaN if
    the patch has too few known depths."""
    h, w = depth.shape
    n = int(cfg.depth_patch)
    u0, v0 = int(round(uv[0])), int(round(uv[1]))
    if not (n <= u0 < w - n and n <= v0 < h - n):
        return math.nan, math.nan
    patch = depth[v0 - n : v0 + n + 1, u0 - n : u0 + n + 1].astype(np.float64)
    vv, uu = np.mgrid[-n : n + 1, -n : n + 1]
    known = np.isfinite(patch) & (patch > 0)
    if known.mean() < cfg.min_depth_fraction:
        return math.nan, math.nan
    A = np.stack([uu[known], vv[known], np.ones(int(known.sum()))], axis=1).astype(np.float64)
    z = patch[known]
    keep = np.ones(z.size, dtype=bool)
    for _ in range(2):  # fit, trim points beyond 3 robust sigmas, fit again
        coef, *_ = np.linalg.lstsq(A[keep], z[keep], rcond=None)
        res = z - A @ coef
        sigma = 1.4826 * np.median(np.abs(res[keep])) + 3e-4  # floor: 0.3 mm
        keep = np.abs(res) <= 3.0 * sigma
        if keep.sum() < 3:
            return math.nan, math.nan
    rms = float(np.sqrt(np.mean((z[keep] - A[keep] @ coef) ** 2)))
    if keep.sum() < cfg.min_depth_fraction * patch.size:
        return math.nan, rms  # most of the patch is not on one plane
    du, dv = uv[0] - u0, uv[1] - v0
    return float(coef[0] * du + coef[1] * dv + coef[2]), rms


def measure_target(
    frame: RGBDFrame, target: TargetConfig, cfg: MeasureConfig | None = None
) -> tuple[TargetObservation | None, str]:
    """The board in ``frame`` (observation, "") or (None, reason it was not usable)."""
    cfg = cfg or MeasureConfig()
    corners = detect_target(frame.color, target)
    if corners is None:
        return None, "checkerboard not found in the colour image"
    uv = board_center_pixel(corners, target)
    z, rms = _patch_depth(frame.depth, uv, cfg)
    if not math.isfinite(z):
        return None, (f"too little depth around the board centre ({cfg.depth_patch}-px patch at "
                      f"u={uv[0]:.1f}, v={uv[1]:.1f})")
    if rms > cfg.max_patch_rms:
        return None, (f"depth around the board centre is not flat (rms {rms * 1e3:.1f} mm > "
                      f"{cfg.max_patch_rms * 1e3:.1f} mm): occluded?")
    K = frame.intrinsics
    p = np.array([(uv[0] - K.cx) / K.fx * z, (uv[1] - K.cy) / K.fy * z, z])
    return TargetObservation(center_uv=uv, p_cam=p, corners=corners, patch_rms=rms), ""


# --------------------------------------------------------------------------------------------
# Solving the camera pose
# --------------------------------------------------------------------------------------------


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True):
    """(s, R, t) minimising sum |dst_i - (s R src_i + t)|^2 (Umeyama 1991); s = 1 if not
    ``with_scale``. ``src``, ``dst``: (N, 3), N >= 3."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / src.shape[0]
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_s = (xs**2).sum() / src.shape[0]
    s = float(np.trace(np.diag(D) @ S) / var_s) if with_scale else 1.0
    t = mu_d - s * R @ mu_s
    return s, R, t


@dataclass
class CalibrationResult:
    """The solved camera pose. ``residuals``: |p_base - (s R p_cam + t)| per pose (m);
    ``inliers``: the poses the solution was fitted to."""

    T_base_cam: np.ndarray
    depth_scale: float
    residuals: np.ndarray
    inliers: np.ndarray

    @property
    def rms(self) -> float:
        """RMS residual over the inliers, metres."""
        return float(np.sqrt(np.mean(self.residuals[self.inliers] ** 2)))


def _apply(s: float, R: np.ndarray, t: np.ndarray, p: np.ndarray) -> np.ndarray:
    return s * p @ R.T + t


def solve_camera_pose(
    p_cam: np.ndarray, p_base: np.ndarray, cfg: SolverConfig | None = None
) -> CalibrationResult:
    """T_base_cam and depth scale from paired points (camera frame as measured, base frame),
    with RANSAC outlier rejection (see the module docstring)."""
    cfg = cfg or SolverConfig()
    p_cam = np.asarray(p_cam, dtype=np.float64).reshape(-1, 3)
    p_base = np.asarray(p_base, dtype=np.float64).reshape(-1, 3)
    n = p_cam.shape[0]
    if p_base.shape[0] != n:
        raise ValueError(f"{n} camera points but {p_base.shape[0]} base points")
    if n < max(cfg.min_poses, 3):
        raise CalibrationError(f"only {n} valid target poses; at least {max(cfg.min_poses, 3)} "
                               f"are needed: make the board visible at more grid poses")
    rng = np.random.default_rng(cfg.seed)
    thr = float(cfg.inlier_threshold)
    best: np.ndarray | None = None
    best_key = (-1, math.inf)
    spread = np.linalg.norm(p_base - p_base.mean(axis=0), axis=1).max()
    for _ in range(int(cfg.ransac_iterations)):
        idx = rng.choice(n, 3, replace=False)
        a, b, c = p_base[idx]
        if np.linalg.norm(np.cross(b - a, c - a)) < 1e-3 * spread**2:
            continue  # nearly collinear sample: rotation about its line undetermined
        s, R, t = umeyama(p_cam[idx], p_base[idx], cfg.fit_depth_scale)
        if not (0.5 < s < 2.0):
            continue
        res = np.linalg.norm(_apply(s, R, t, p_cam) - p_base, axis=1)
        inl = res < thr
        key = (int(inl.sum()), float(np.sum(np.minimum(res, thr) ** 2)))
        if key[0] > best_key[0] or (key[0] == best_key[0] and key[1] < best_key[1]):
            best, best_key = inl, key
    # no consensus sample: start from all points
    inliers = best if best is not None and best.sum() >= 3 else np.ones(n, dtype=bool)
    for _ in range(20):  # refit on the inliers until the set is stable
        s, R, t = umeyama(p_cam[inliers], p_base[inliers], cfg.fit_depth_scale)
        res = np.linalg.norm(_apply(s, R, t, p_cam) - p_base, axis=1)
        new = res < thr
        if new.sum() < 3 or np.array_equal(new, inliers):
            inliers = new
            break
        inliers = new
    if inliers.sum() < cfg.min_poses:
        raise CalibrationError(
            f"only {int(inliers.sum())} of {n} poses agree within {thr * 1e3:.1f} mm (residuals "
            f"{np.round(np.sort(res) * 1e3, 1).tolist()} mm); need {cfg.min_poses}: check "
            f"target.mount_xyz / mount_rpy, or raise solver.inlier_threshold"
        )
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return CalibrationResult(T_base_cam=T, depth_scale=float(s), residuals=res, inliers=inliers)


# --------------------------------------------------------------------------------------------
# Planning the poses and running the procedure
# --------------------------------------------------------------------------------------------


def _frame_with_z(z: np.ndarray) -> np.ndarray:
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def plan_target_poses(
    grid: GridConfig, camera_position: np.ndarray, T_tool0_target: np.ndarray, steps: int = 72
) -> list[np.ndarray]:
    """T_base_target at every grid point, in serpentine order: the board's face (z) looks at
    ``camera_position``, and about that axis the board is turned so the flange sits towards the
    robot base (the board then sticks out away from the arm, which cannot hide it)."""
    for name in ("center", "extent", "counts"):
        if len(getattr(grid, name)) != 3:
            raise ValueError(f"grid.{name} needs 3 values (x, y, z)")
    if min(grid.counts) < 1:
        raise ValueError(f"grid.counts must be >= 1 each, got {list(grid.counts)}")
    cam = np.asarray(camera_position, dtype=float)
    axes = []
    for c, e, k in zip(grid.center, grid.extent, grid.counts, strict=True):
        axes.append(np.array([float(c)]) if int(k) == 1 else
                    float(c) + float(e) * (np.linspace(0.0, 1.0, int(k)) - 0.5))
    o_target = -T_tool0_target[:3, :3].T @ T_tool0_target[:3, 3]  # flange in the target frame
    poses = []
    for iz, z in enumerate(axes[2]):
        ys = axes[1] if iz % 2 == 0 else axes[1][::-1]
        for iy, y in enumerate(ys):
            xs = axes[0] if (iz * len(ys) + iy) % 2 == 0 else axes[0][::-1]
            for x in xs:
                p = np.array([x, y, z])
                R0 = _frame_with_z(cam - p)
                radial = -p[:2] / max(np.linalg.norm(p[:2]), 1e-9)  # towards the base
                best_R, best_score = R0, -math.inf
                for phi in np.linspace(0.0, 2 * math.pi, steps, endpoint=False):
                    c, s = math.cos(phi), math.sin(phi)
                    R = R0 @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                    score = float((R @ o_target)[:2] @ radial)
                    if score > best_score:
                        best_R, best_score = R, score
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = best_R, p
                poses.append(T)
    return poses


@dataclass
class Correspondence:
    """One visited pose: what was planned, measured, and whether it was used."""

    index: int
    q: np.ndarray | None = None
    p_base: np.ndarray | None = None
    observation: TargetObservation | None = None
    skipped: str = ""  # reason, "" if the pose gave a measurement


@dataclass
class CalibrationRun:
    result: CalibrationResult
    correspondences: list[Correspondence] = field(default_factory=list)

    @property
    def used(self) -> list[Correspondence]:
        return [c for c in self.correspondences if not c.skipped]

    def report(self) -> str:
        """Residual table, one line per pose."""
        lines = []
        k = 0
        for c in self.correspondences:
            if c.skipped:
                lines.append(f"  pose {c.index:3d}: skipped ({c.skipped})")
                continue
            r = self.result.residuals[k] * 1e3
            tag = "" if self.result.inliers[k] else "  OUTLIER (not used)"
            lines.append(f"  pose {c.index:3d}: residual {r:6.2f} mm{tag}")
            k += 1
        res = self.result
        lines.append(f"  {int(res.inliers.sum())} inliers of {len(res.residuals)} measured poses "
                     f"({len(self.correspondences)} planned); rms {res.rms * 1e3:.2f} mm, "
                     f"max {res.residuals[res.inliers].max() * 1e3:.2f} mm; depth scale "
                     f"{res.depth_scale:.5f}")
        return "\n".join(lines)


def calibrate(
    arm,
    camera,
    move_to: Callable[[np.ndarray], object],
    cfg: CalibrationConfig,
    camera_position_guess: np.ndarray,
    ik_nearest: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    fk: Callable[[np.ndarray], np.ndarray] | None = None,
    warn: Callable[[str], None] = print,
) -> CalibrationRun:
    """Visit the grid, measure the board at each pose, solve the camera pose.

    ``move_to(q)`` drives ``arm`` to joints ``q``; ``ik_nearest(T_base_tool0, q_ref)`` and
    ``fk(q)`` default to ``pushgrasp.kinematics``; ``camera.read()`` gives frames whose depth is
    in metres as measured, with no earlier calibration scale applied (the solved scale corrects
    it). Raises ``CalibrationError`` with fewer than ``cfg.solver.min_poses`` usable poses.
    """
    if ik_nearest is None or fk is None:
        from pushgrasp.kinematics import dh, ik

        ik_nearest = ik_nearest or ik.ik_nearest
        fk = fk or dh.fk
    T_tt = target_transform(cfg.target)
    T_tt_inv = np.linalg.inv(T_tt)
    poses = plan_target_poses(cfg.grid, np.asarray(camera_position_guess, float), T_tt)
    corr: list[Correspondence] = []
    for i, T_target in enumerate(poses):
        c = Correspondence(index=i)
        corr.append(c)
        q_now = np.asarray(arm.joint_positions(), dtype=float)
        try:
            q_goal = ik_nearest(T_target @ T_tt_inv, q_now)
        except ValueError as exc:  # kinematics.ik.UnreachableError
            c.skipped = f"unreachable: {exc}"
            warn(f"calibration pose {i}: skipped, {c.skipped}")
            continue
        move_to(q_goal)
        frame = camera.read()
        q = np.asarray(arm.joint_positions(), dtype=float)
        obs, why = measure_target(frame, cfg.target, cfg.measure)
        if obs is None:
            c.skipped = why
            warn(f"calibration pose {i}: skipped, {why}")
            continue
        c.q, c.observation = q, obs
        c.p_base = (fk(q) @ T_tt)[:3, 3]
    used = [c for c in corr if not c.skipped]
    if len(used) < cfg.solver.min_poses:
        raise CalibrationError(
            f"the board was measured at only {len(used)} of {len(poses)} poses; at least "
            f"{cfg.solver.min_poses} are needed: check that the camera sees the grid "
            f"(grid.center / grid.extent) and the board (target.*)"
        )
    # a used pose holds its measurement (the loop above sets both or skips the pose)
    measured = [(c.observation, c.p_base) for c in used]
    result = solve_camera_pose(
        np.array([obs.p_cam for obs, _ in measured if obs is not None]),
        np.array([p for obs, p in measured if obs is not None]), cfg.solver,
    )
    return CalibrationRun(result=result, correspondences=corr)


def pose_error(T_estimate: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(distance between the two origins in m, angle of the relative rotation in degrees)."""
    Ta, Tb = np.asarray(T_estimate, dtype=float), np.asarray(T_true, dtype=float)
    cos = (np.trace(Ta[:3, :3].T @ Tb[:3, :3]) - 1.0) / 2.0
    return (float(np.linalg.norm(Ta[:3, 3] - Tb[:3, 3])),
            float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))


# --------------------------------------------------------------------------------------------
# The pose file
# --------------------------------------------------------------------------------------------


def write_camera_pose(path: str, result: CalibrationResult, intrinsics: CameraIntrinsics | None
                      = None, extra: dict | None = None) -> str:
    """Write the pose file (``hal.camera_pose`` format) atomically, with the residuals."""
    if not (math.isfinite(result.depth_scale) and result.depth_scale > 0):
        raise CalibrationError(f"refusing to write a depth scale of {result.depth_scale}")
    payload = {
        "rms_residual_m": result.rms,
        "n_inliers": int(result.inliers.sum()),
        "n_measured": int(len(result.residuals)),
        "residuals_m": [float(r) for r in result.residuals],
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    if intrinsics is not None:
        payload["intrinsics"] = {k: getattr(intrinsics, k)
                                 for k in ("width", "height", "fx", "fy", "cx", "cy")}
    payload.update(extra or {})
    T = check_pose(result.T_base_cam, "calibrated T_base_cam")
    return hal_camera_pose.write_camera_pose(path, T, result.depth_scale, payload)


load_camera_pose = hal_camera_pose.load_camera_pose
