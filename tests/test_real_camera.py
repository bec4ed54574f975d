"""RealSenseCamera without the library: the install message, raw-frame conversion, and the
device flow against a stubbed ``pyrealsense2`` module."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest

from pushgrasp.hal.interfaces import CameraIntrinsics, HardwareError, NotConnected, RGBDFrame
from pushgrasp.hal.real import camera as cam
from pushgrasp.hal.real.config import CameraConfig

POSE = np.array([[0.0, -1.0, 0.0, -0.5], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.75],
                 [0.0, 0.0, 0.0, 1.0]])


def test_missing_pyrealsense2_names_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import fails
    with pytest.raises(HardwareError, match=r"pip install 'pushgrasp\[real\]'"):
        cam.import_realsense()
    with pytest.raises(HardwareError, match="pyrealsense2"):
        cam.RealSenseCamera(CameraConfig(), T_base_cam=POSE).connect()


def test_frames_to_rgbd_scales_depth_and_marks_unknown():
    K = CameraIntrinsics(4, 3, 600.0, 601.0, 2.0, 1.5)
    color = np.arange(36, dtype=np.uint8).reshape(3, 4, 3)
    raw = np.array([[0, 1000, 2000, 65535], [500, 750, 1, 2], [3, 4, 5, 6]], dtype=np.uint16)
    f = cam.frames_to_rgbd(color, raw, 0.001, K, POSE, timestamp=3.0, max_depth=2.0)
    assert isinstance(f, RGBDFrame) and f.depth.dtype == np.float32
    assert f.depth[0, 0] == 0.0 and f.depth[0, 3] == 0.0  # no return / beyond max_depth
    assert f.depth[0, 1] == pytest.approx(1.0) and f.depth[1, 1] == pytest.approx(0.75)
    assert f.depth[0, 2] == pytest.approx(2.0)
    np.testing.assert_array_equal(f.color, color)
    np.testing.assert_array_equal(f.T_base_cam, POSE)
    with pytest.raises(HardwareError, match="depth scale"):
        cam.frames_to_rgbd(color, raw, 0.0, K, POSE)


def test_camera_pose_file_formats_and_errors(tmp_path):
    txt = tmp_path / "camera_pose.txt"
    np.savetxt(txt, POSE)
    np.testing.assert_allclose(cam.load_camera_pose(str(txt))[0], POSE)
    npy = tmp_path / "pose.npy"
    np.save(npy, POSE)
    np.testing.assert_allclose(cam.load_camera_pose(str(npy))[0], POSE)
    js = tmp_path / "pose.json"
    js.write_text(json.dumps({"T_base_cam": POSE.tolist()}))
    np.testing.assert_allclose(cam.load_camera_pose(str(js))[0], POSE)
    with pytest.raises(FileNotFoundError, match="pushgrasp-calibrate"):
        cam.load_camera_pose(str(tmp_path / "missing.txt"))
    bad = tmp_path / "bad.txt"
    np.savetxt(bad, 2 * POSE)
    with pytest.raises(ValueError, match="not a rigid transform"):
        cam.load_camera_pose(str(bad))
    short = tmp_path / "short.txt"
    np.savetxt(short, POSE[:3])
    with pytest.raises(ValueError, match="4x4"):
        cam.load_camera_pose(str(short))


# --------------------------------------------------------------------------------------------
# A stub of the pyrealsense2 API surface the camera uses
# --------------------------------------------------------------------------------------------


def make_rs(serials=("123456",), depth_scale=0.00025, fx=612.5):
    rs = types.SimpleNamespace()
    rs.stream = types.SimpleNamespace(depth="depth", color="color")
    rs.format = types.SimpleNamespace(z16="z16", rgb8="rgb8")
    rs.camera_info = types.SimpleNamespace(serial_number="serial")
    calls = {"streams": [], "devices": [], "aligned_to": None, "stopped": 0, "waits": 0}
    rs.calls = calls

    class Device:
        def __init__(self, serial):
            self.serial = serial

        def get_info(self, what):
            assert what == "serial"
            return self.serial

        def first_depth_sensor(self):
            return types.SimpleNamespace(get_depth_scale=lambda: depth_scale)

    class Context:
        def query_devices(self):
            return [Device(s) for s in serials]

    class Config:
        def enable_device(self, serial):
            calls["devices"].append(serial)

        def enable_stream(self, stream, w, h, fmt, fps):
            calls["streams"].append((stream, w, h, fmt, fps))

    intr = types.SimpleNamespace(width=640, height=480, fx=fx, fy=fx + 1, ppx=321.0, ppy=239.5)

    class Frame:
        def __init__(self, data):
            self.data = data

        def get_data(self):
            return self.data

        def get_frame_number(self):
            return 7

        def __bool__(self):
            return True

    class FrameSet:
        def get_depth_frame(self):
            return Frame(np.full((480, 640), 4000, dtype=np.uint16))

        def get_color_frame(self):
            return Frame(np.full((480, 640, 3), 9, dtype=np.uint8))

    class Profile:
        def get_device(self):
            return Device(serials[0])

        def get_stream(self, which):
            assert which == "color"
            return types.SimpleNamespace(as_video_stream_profile=lambda: types.SimpleNamespace(
                get_intrinsics=lambda: intr))

    class Pipeline:
        def start(self, config):
            return Profile()

        def wait_for_frames(self, timeout_ms):
            calls["waits"] += 1
            return FrameSet()

        def stop(self):
            calls["stopped"] += 1

    class Align:
        def __init__(self, to):
            calls["aligned_to"] = to

        def process(self, frames):
            return frames

    rs.context, rs.config, rs.pipeline, rs.align = Context, Config, Pipeline, Align
    return rs


def test_camera_reads_intrinsics_scale_and_aligns_depth_to_color():
    rs = make_rs()
    c = cam.RealSenseCamera(CameraConfig(warmup_frames=3), T_base_cam=POSE, rs=rs)
    with pytest.raises(NotConnected):
        c.read()
    with c:
        assert c.intrinsics == CameraIntrinsics(640, 480, 612.5, 613.5, 321.0, 239.5)
        assert c.depth_scale == 0.00025 and rs.calls["aligned_to"] == "color"
        assert ("depth", 640, 480, "z16", 30) in rs.calls["streams"]
        assert ("color", 640, 480, "rgb8", 30) in rs.calls["streams"]
        assert rs.calls["waits"] == 3  # warm-up frames dropped
        f = c.read()
        assert f.depth[0, 0] == pytest.approx(1.0)  # 4000 units * 0.25 mm
        assert f.color[0, 0, 0] == 9 and f.meta["serial"] == "123456"
        np.testing.assert_array_equal(c.pose, POSE)
    assert rs.calls["stopped"] == 1 and not c.is_connected


def test_no_camera_or_wrong_serial_is_a_clear_error():
    with pytest.raises(HardwareError, match="no RealSense camera found"):
        cam.RealSenseCamera(CameraConfig(), T_base_cam=POSE, rs=make_rs(serials=())).connect()
    with pytest.raises(HardwareError, match="'999' not found; connected: 123456"):
        cam.RealSenseCamera(CameraConfig(serial="999"), T_base_cam=POSE, rs=make_rs()).connect()
