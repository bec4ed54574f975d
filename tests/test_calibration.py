"""Calibration pieces without the simulator: target measurement on exact synthetic frames,
the similarity solver with outliers, pose planning, and the pose file."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from pushgrasp.hal.interfaces import CameraIntrinsics, RGBDFrame
from pushgrasp.perception import calibration as cal
from pushgrasp.perception.calibration import (
    CalibrationError,
    CalibrationResult,
    load_camera_pose,
    measure_target,
    plan_target_poses,
    rpy_matrix,
    solve_camera_pose,
    target_transform,
    umeyama,
    write_camera_pose,
)
from pushgrasp.perception.config import GridConfig, SolverConfig, TargetConfig
from pushgrasp.perception.synthetic import render_board

K = CameraIntrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
TARGET = TargetConfig()


def _pose(rpy, xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(*rpy)
    T[:3, 3] = xyz
    return T


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@pytest.mark.parametrize(
    "rpy, xyz",
    [((np.pi, 0.0, 0.5), (0.05, -0.03, 0.5)), ((np.pi + 0.6, 0.3, -1.0), (-0.08, 0.06, 0.65))],
)
def test_board_centre_measured_to_a_tenth_of_a_millimetre(rpy, xyz):
    T_cam_board = _pose(rpy, xyz)
    frame = render_board(K, T_cam_board, (5, 4), TARGET.square_size, TARGET.margin)
    obs, why = measure_target(frame, TARGET)
    assert obs is not None, why
    assert obs.corners.shape == (20, 2)
    np.testing.assert_allclose(obs.p_cam, T_cam_board[:3, 3], atol=1e-4)


def test_board_not_seen_or_occluded_is_reported_not_measured():
    T_cam_board = _pose((np.pi, 0.0, 0.2), (0.0, 0.0, 0.5))
    frame = render_board(K, T_cam_board, (5, 4), TARGET.square_size, TARGET.margin)
    blank = RGBDFrame(np.full_like(frame.color, 128), frame.depth, K, np.eye(4))
    obs, why = measure_target(blank, TARGET)
    assert obs is None and "not found" in why
    # Depth missing at the centre (a hole in the depth image) -> skipped, with the reason.
    depth = frame.depth.copy()
    depth[200:280, 280:360] = 0.0
    obs, why = measure_target(RGBDFrame(frame.color, depth, K, np.eye(4)), TARGET)
    assert obs is None and "depth" in why


def test_umeyama_recovers_an_exact_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(10, 3))
    R = rpy_matrix(0.3, -1.1, 2.0)
    dst = 1.03 * src @ R.T + [0.1, -0.2, 0.7]
    s, R_hat, t = umeyama(src, dst)
    assert abs(s - 1.03) < 1e-12 and np.allclose(R_hat, R) and np.allclose(t, [0.1, -0.2, 0.7])
    s, R_rigid, _ = umeyama(src, src @ R.T, with_scale=False)
    assert s == 1.0 and np.allclose(R_rigid, R)


def _scene(n: int, rng, scale: float = 0.98, noise: float = 0.0003):
    T_base_cam = _pose((np.pi - 0.2, 0.1, 1.6), (-0.55, 0.02, 0.76))
    p_base = rng.uniform([-0.6, -0.1, 0.06], [-0.4, 0.1, 0.22], size=(n, 3))
    p_true_cam = (p_base - T_base_cam[:3, 3]) @ T_base_cam[:3, :3]
    p_meas = p_true_cam / scale + rng.normal(0.0, noise, size=(n, 3))  # depth reads 1/scale
    return T_base_cam, p_base, p_meas


def test_solver_recovers_pose_and_depth_scale_and_rejects_outliers():
    rng = np.random.default_rng(1)
    T_true, p_base, p_cam = _scene(27, rng)
    p_cam[[3, 11, 20]] += [[0.0, 0.0, 0.03], [0.02, -0.01, 0.0], [0.0, 0.0, -0.05]]  # bad data
    res = solve_camera_pose(p_cam, p_base)
    assert list(np.flatnonzero(~res.inliers)) == [3, 11, 20]
    assert np.linalg.norm(res.T_base_cam[:3, 3] - T_true[:3, 3]) < 0.001
    assert _angle_deg(res.T_base_cam[:3, :3], T_true[:3, :3]) < 0.1
    assert abs(res.depth_scale - 0.98) / 0.98 < 0.002
    assert res.rms < 0.001 and res.residuals.shape == (27,)


def test_solver_without_scale_is_rigid_and_too_few_poses_is_a_clear_error():
    rng = np.random.default_rng(2)
    T_true, p_base, p_cam = _scene(8, rng, scale=1.0, noise=0.0)
    res = solve_camera_pose(p_cam, p_base, SolverConfig(fit_depth_scale=False))
    assert res.depth_scale == 1.0 and np.allclose(res.T_base_cam, T_true, atol=1e-9)
    with pytest.raises(CalibrationError, match="at least 4"):
        solve_camera_pose(p_cam[:3], p_base[:3])
    garbage = rng.normal(size=(8, 3))  # nothing agrees
    with pytest.raises(CalibrationError, match="agree"):
        solve_camera_pose(garbage, p_base)


def test_planned_poses_face_the_camera_and_keep_the_flange_towards_the_base():
    grid = GridConfig(center=[-0.5, 0.0, 0.14], extent=[0.2, 0.2, 0.16], counts=[3, 2, 2])
    cam = np.array([-0.58, 0.0, 0.75])
    T_tt = target_transform(TARGET)
    poses = plan_target_poses(grid, cam, T_tt)
    assert len(poses) == 12
    centres = np.array([T[:3, 3] for T in poses])
    assert sorted(map(tuple, np.round(centres, 6))) == sorted(
        (x, y, z) for x in (-0.6, -0.5, -0.4) for y in (-0.1, 0.1) for z in (0.06, 0.22)
    )
    assert np.all(np.linalg.norm(np.diff(centres, axis=0), axis=1) <= 0.2 + 1e-9)  # serpentine
    for T in poses:
        to_cam = (cam - T[:3, 3]) / np.linalg.norm(cam - T[:3, 3])
        assert np.isclose(T[:3, 2] @ to_cam, 1.0)
        flange = (T @ np.linalg.inv(T_tt))[:3, 3]
        assert np.linalg.norm(flange[:2]) < np.linalg.norm(T[:3, 3][:2])


def test_pose_file_round_trip_and_atomic_write(tmp_path, monkeypatch):
    T = _pose((np.pi, 0.05, 1.5), (-0.5, 0.01, 0.75))
    res = CalibrationResult(T, 1.0123, np.array([0.001, 0.0005, 0.02]),
                            np.array([True, True, False]))
    path = tmp_path / "poses" / "camera_pose.json"
    write_camera_pose(str(path), res, intrinsics=K)
    T_read, scale = load_camera_pose(str(path))
    assert np.array_equal(T_read, T) and scale == 1.0123
    data = json.loads(path.read_text())
    assert data["format"] == cal.POSE_FILE_FORMAT and data["n_inliers"] == 2
    assert data["intrinsics"]["fx"] == 615.0
    before = path.read_text()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", boom)
    with pytest.raises(OSError):
        write_camera_pose(str(path), CalibrationResult(np.eye(4), 1.0, res.residuals, res.inliers))
    assert path.read_text() == before
    assert os.listdir(path.parent) == ["camera_pose.json"]  # no temporary file left behind


def test_pose_file_errors_name_the_file_and_the_fix(tmp_path):
    with pytest.raises(FileNotFoundError, match="pushgrasp-calibrate"):
        load_camera_pose(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_camera_pose(str(bad))
    bad.write_text(json.dumps({"T_base_cam": np.diag([1.0, 1.0, -1.0, 1.0]).tolist()}))
    with pytest.raises(ValueError, match="rotation"):
        load_camera_pose(str(bad))
    with pytest.raises(CalibrationError, match="depth scale"):
        write_camera_pose(str(tmp_path / "x.json"),
                          CalibrationResult(np.eye(4), float("nan"), np.zeros(4), np.ones(4, bool)))
