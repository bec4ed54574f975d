"""Calibration end to end in the simulation: the arm carries the checkerboard, the app solves the
camera pose; the simulator's own camera pose is the truth."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")

from hydra import compose, initialize_config_module  # noqa: E402

from pushgrasp.apps import calibrate as app  # noqa: E402
from pushgrasp.hal.interfaces import Camera, RGBDFrame  # noqa: E402
from pushgrasp.hal.sim.calibration_target import BOARD_BODY, set_occluder  # noqa: E402
from pushgrasp.perception.calibration import CalibrationError  # noqa: E402

os.environ.setdefault("MUJOCO_GL", "egl")

DEPTH_ERROR = 1.02  # the harness camera reads every depth 2 % long


def _cfg(*overrides: str):
    with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
        return app.calibrate_config(compose("calibrate", overrides=list(overrides)))


class HarnessCamera(Camera):
    """The sim camera with a depth scale error, an occluder at some captures and a corrupted
    depth image at others (capture numbers count from 0)."""

    def __init__(self, world, depth_factor=1.0, occlude=(), corrupt=()):
        self.world, self.inner = world, world.camera
        self.depth_factor, self.occlude, self.corrupt = depth_factor, set(occlude), set(corrupt)
        self.captures = 0

    def connect(self):
        self.inner.connect()

    def disconnect(self):
        self.inner.disconnect()

    @property
    def is_connected(self):
        return self.inner.is_connected

    @property
    def intrinsics(self):
        return self.inner.intrinsics

    @property
    def pose(self):
        return self.inner.pose

    def read(self) -> RGBDFrame:
        n, self.captures = self.captures, self.captures + 1
        if n in self.occlude:
            board = self.world.data.xpos[self.world.model.body(BOARD_BODY).id].copy()
            cam = self.inner.pose[:3, 3]
            set_occluder(self.world, board + 0.35 * (cam - board), facing=cam - board)
        frame = self.inner.read()
        set_occluder(self.world, None)
        depth = frame.depth * np.float32(self.depth_factor)
        if n in self.corrupt:
            depth = depth + np.float32(0.02)  # e.g. a multipath reflection: 2 cm too far
        return RGBDFrame(frame.color, depth, frame.intrinsics, frame.T_base_cam)


def _rotation_error_deg(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))))


@pytest.mark.parametrize("noise", [0.0, 0.002])
def test_sim_calibration_recovers_pose_and_depth_scale_and_skips_bad_data(tmp_path, capsys,
                                                                          noise):
    out = tmp_path / "camera_pose.json"
    cfg = _cfg(f"output={out}", f"robot.camera.depth_noise_std={noise}")
    world = app.build_calibration_world(cfg)
    T_true = world.camera.pose
    # Perturbed initial guess: the board is aimed at a point 6 cm off the real camera.
    cfg.initial_position = (T_true[:3, 3] + [0.04, -0.03, 0.03]).tolist()
    cam = HarnessCamera(world, DEPTH_ERROR, occlude={4}, corrupt={9})
    run, path = app.run_calibration(cfg, world=world, camera=cam)
    res = run.result

    assert np.linalg.norm(res.T_base_cam[:3, 3] - T_true[:3, 3]) <= 0.002
    assert _rotation_error_deg(res.T_base_cam[:3, :3], T_true[:3, :3]) <= 0.2
    assert abs(res.depth_scale * DEPTH_ERROR - 1.0) <= 0.005

    skipped = [c.index for c in run.correspondences if c.skipped]
    assert skipped == [4], "the occluded capture must be skipped, and only it"
    assert "pose 4: skipped" in capsys.readouterr().err
    used = [c.index for c in run.used]
    outliers = [used[k] for k in np.flatnonzero(~res.inliers)]
    assert outliers == [9], "the corrupted depth must be rejected as an outlier"
    assert res.rms < 0.001

    data = json.loads(out.read_text())
    assert path == str(out) and np.allclose(data["T_base_cam"], res.T_base_cam)
    assert data["depth_scale"] == pytest.approx(res.depth_scale)


def test_too_few_visible_poses_is_an_error_and_keeps_the_old_file(tmp_path):
    out = tmp_path / "camera_pose.json"
    out.write_text('{"old": true}\n')
    cfg = _cfg(f"output={out}", "grid.counts=[2,2,1]")
    world = app.build_calibration_world(cfg)
    cam = HarnessCamera(world, occlude={0, 1})  # 2 of 4 poses seen
    with pytest.raises(CalibrationError, match="only 2 of 4"):
        app.run_calibration(cfg, world=world, camera=cam)
    assert out.read_text() == '{"old": true}\n'


def test_cli_runs_and_writes_the_pose_file(tmp_path):
    out = tmp_path / "pose.json"
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.run(
        [sys.executable, "-m", "pushgrasp.apps.calibrate", "grid.counts=[2,2,2]",
         f"output={out}", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "residual" in proc.stdout and "depth_scale" in proc.stdout
    assert json.loads(out.read_text())["n_inliers"] == 8
    bad = subprocess.run(
        [sys.executable, "-m", "pushgrasp.apps.calibrate", "grid.counts=[2,2]", f"output={out}",
         f"hydra.run.dir={tmp_path / 'run2'}"],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert bad.returncode != 0 and "grid.counts" in bad.stderr + bad.stdout
