"""Calibration on the twin: the board carried by the arm, seen through the RealSense SDK (the
twin's software_device and ``RealSenseCamera``), the solution compared with the twin's true
camera pose, and the pose file read back by the adapter as a later evaluation reads it."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")
pytest.importorskip("pyrealsense2")

from hydra import compose, initialize_config_module  # noqa: E402

from pushgrasp.apps import calibrate as app  # noqa: E402
from pushgrasp.hal.camera_pose import write_camera_pose  # noqa: E402
from pushgrasp.hal.real.camera import RealSenseCamera  # noqa: E402
from pushgrasp.hal.real.config import CameraConfig  # noqa: E402
from pushgrasp.hal.twin.calibration import TwinCalibrationCell  # noqa: E402
from pushgrasp.hal.twin.camera import TwinCamera  # noqa: E402
from pushgrasp.perception.calibration import pose_error  # noqa: E402
from pushgrasp.perception.heightmap import heightmaps  # noqa: E402
from pushgrasp.workspace import Workspace  # noqa: E402

WARMUP = 2


def _cfg(*overrides: str):
    with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
        return app.calibrate_config(compose("calibrate", overrides=list(overrides)))


def test_calibration_through_the_sdk_recovers_the_twins_true_pose(tmp_path, capsys):
    out = tmp_path / "camera_pose.json"
    cfg = _cfg(f"output={out}", "grid.counts=[2,2,2]")
    world = app.build_calibration_world(cfg)  # the MuJoCo cell with the board on the RG2
    clock = lambda: float(world.data.time)  # noqa: E731  the twin's clock: simulated time
    cell = TwinCalibrationCell.without_controller(world, CameraConfig(warmup_frames=WARMUP),
                                                  clock=clock)
    try:
        run, path = app.run_calibration(cfg, world=cell)
        renders = cell.twin_camera.renders
        stamps = list(cell.twin_camera.timestamps)
    finally:
        cell.close()
    T_true = world.camera.true_pose
    dist, angle = pose_error(run.result.T_base_cam, T_true)
    assert dist <= 0.002 and angle <= 0.2
    assert len(run.used) == 8 and run.result.inliers.all()
    assert run.result.depth_scale == pytest.approx(1.0, abs=0.005)
    # every frame came through the SDK: the warm-up, then one render per pose, stamped with
    # the twin's clock as the arm moved between them
    assert renders == WARMUP + 8
    assert np.all(np.diff(stamps[WARMUP - 1:]) > 0)
    text = capsys.readouterr().out
    assert f"error against the true camera pose: {dist * 1e3:.2f} mm, {angle:.3f} deg" in text
    data = json.loads(out.read_text())
    assert data["error_vs_true_pose"] == pytest.approx(
        {"translation_m": dist, "rotation_deg": angle})
    assert data["intrinsics"]["fx"] == pytest.approx(world.camera.intrinsics.fx)

    # a later run on the twin reads the file through robot.camera.pose_file
    twin = TwinCamera(world.camera, clock=clock)
    try:
        with RealSenseCamera(CameraConfig(pose_file=path, warmup_frames=1),
                             frame_source=twin) as cam:
            frame = cam.read()
            np.testing.assert_allclose(cam.pose, run.result.T_base_cam)
            assert cam.depth_correction == pytest.approx(run.result.depth_scale)
    finally:
        twin.close()
    truth = world.camera.read()
    ws = Workspace()
    dh = np.abs(heightmaps(frame, ws).height - heightmaps(truth, ws).height)
    assert np.median(dh) < 0.001 and np.percentile(dh, 95) < 0.002


def test_a_twin_camera_that_does_not_render_the_truth_is_refused(tmp_path):
    pose = tmp_path / "old_pose.json"
    write_camera_pose(str(pose), np.eye(4), 1.0, {})
    cfg = _cfg(f"output={tmp_path / 'p.json'}", f"robot.camera.pose_file={pose}")
    world = app.build_calibration_world(cfg)
    with pytest.raises(ValueError, match="leave its camera.pose_file null"):
        TwinCalibrationCell.without_controller(world)


def test_pushgrasp_calibrate_robot_twin_moves_the_board_over_urscript(tmp_path, capsys):
    out = tmp_path / "twin_pose.json"
    cfg = _cfg("robot=twin", "robot.time_scale=4", "grid.counts=[2,2,2]",
               "robot.real.camera.warmup_frames=2", f"output={out}")
    cell = app.build_calibration_world(cfg)
    try:
        assert type(cell.arm).__name__ == "UR5Arm"  # the real adapter, over RTDE + URScript
        run, path = app.run_calibration(cfg, world=cell)
        T_true = cell.true_camera_pose
        stamps = np.array(cell.twin_camera.timestamps) / 1000.0
    finally:
        cell.close()
    dist, angle = pose_error(run.result.T_base_cam, T_true)
    assert dist <= 0.002 and angle <= 0.2
    assert len(run.used) == 8
    # the SDK timestamps are the controller's clock, running 4x wall time
    assert stamps[-1] > stamps[0] > 0
    text = capsys.readouterr().out
    assert "error against the true camera pose" in text
    assert f"robot.real.camera.pose_file={path}" in text

    # the file is what a later robot=twin run reads
    from pushgrasp.apps.build import build_world
    from pushgrasp.apps.config import eval_config

    with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
        eval_cfg = compose("eval", overrides=["robot=twin", f"robot.real.camera.pose_file={path}",
                                              "robot.real.camera.warmup_frames=1"])
    twin = build_world(eval_config(eval_cfg).robot, seed=0)
    try:
        twin.camera.connect()
        np.testing.assert_allclose(twin.camera.pose, run.result.T_base_cam)
        assert twin.camera.read().timestamp >= 0.0
    finally:
        twin.close()
