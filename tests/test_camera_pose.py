"""The camera pose file: one format written by calibration and read by the sim and real cameras."""

import json

import numpy as np
import pytest

from pushgrasp.hal.camera_pose import POSE_FILE_FORMAT, load_camera_pose, write_camera_pose
from pushgrasp.hal.sim import SimConfig, SimWorld


def _pose(yaw: float, t) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = t
    return T


def test_round_trip_and_formats(tmp_path):
    T = _pose(0.3, (-0.5, 0.02, 0.8))
    path = write_camera_pose(str(tmp_path / "sub" / "camera_pose.json"), T, 1.01, {"note": "x"})
    data = json.loads(open(path).read())
    assert data["format"] == POSE_FILE_FORMAT and data["note"] == "x"
    T_read, scale = load_camera_pose(path)
    assert np.array_equal(T_read, T) and scale == 1.01
    np.savetxt(tmp_path / "camera_pose.txt", T)  # VPG's format
    np.save(tmp_path / "pose.npy", T)
    for name in ("camera_pose.txt", "pose.npy"):
        T_read, scale = load_camera_pose(str(tmp_path / name))
        assert np.allclose(T_read, T) and scale == 1.0


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="pushgrasp-calibrate"):
        load_camera_pose(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"T_base_cam": (2 * np.eye(4)).tolist()}))
    with pytest.raises(ValueError, match="bad.json.*rigid"):
        load_camera_pose(str(bad))
    bad.write_text(json.dumps({"T_base_cam": np.eye(4).tolist(), "depth_scale": -1}))
    with pytest.raises(ValueError, match="depth_scale"):
        load_camera_pose(str(bad))
    with pytest.raises(ValueError, match="depth scale"):
        write_camera_pose(str(tmp_path / "x.json"), np.eye(4), float("nan"))
    assert not (tmp_path / "x.json").exists()


def test_sim_camera_reports_the_calibrated_pose_and_depth_scale(tmp_path):
    true = SimWorld(SimConfig(), seed=0).camera
    frame_true = true.read()
    shifted = true.true_pose
    shifted[:3, 3] += (0.003, -0.002, 0.001)
    path = write_camera_pose(str(tmp_path / "camera_pose.json"), shifted, 1.02)
    cfg = SimConfig()
    cfg.camera.pose_file = path
    cam = SimWorld(cfg, seed=0).camera
    assert np.allclose(cam.pose, shifted) and np.allclose(cam.true_pose, true.pose)
    frame = cam.read()
    assert np.allclose(frame.T_base_cam, shifted)
    valid = frame_true.depth > 0
    assert np.allclose(frame.depth[valid], 1.02 * frame_true.depth[valid], rtol=1e-6)
