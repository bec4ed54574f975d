"""RealSenseCamera without the library: the install message, raw-frame conversion, and the
device flow against a stubbed ``pyrealsense2`` module."""

from __future__ import annotations

import json
import sys
import time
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

        def get_units(self):
            return depth_scale

        def get_timestamp(self):
            return 1234.5

        def get_frame_timestamp_domain(self):
            return "system_time"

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
        assert f.timestamp == pytest.approx(1.2345)  # the frame's own timestamp, in s
        np.testing.assert_array_equal(c.pose, POSE)
    assert rs.calls["stopped"] == 1 and not c.is_connected


def test_no_camera_or_wrong_serial_is_a_clear_error():
    with pytest.raises(HardwareError, match="no RealSense camera found"):
        cam.RealSenseCamera(CameraConfig(), T_base_cam=POSE, rs=make_rs(serials=())).connect()
    with pytest.raises(HardwareError, match="'999' not found; connected: 123456"):
        cam.RealSenseCamera(CameraConfig(serial="999"), T_base_cam=POSE, rs=make_rs()).connect()


# --------------------------------------------------------------------------------------------
# Through the real SDK: pyrealsense2's software_device (no camera needed)
# --------------------------------------------------------------------------------------------

W, H = 160, 120
DEPTH_K = (140.0, 140.0, 79.5, 59.5)  # fx, fy, ppx, ppy of the depth imager
COLOR_K = (160.0, 161.0, 80.3, 60.1)  # the colour imager differs, as on a D435
BASELINE = 0.015  # m: p_color = p_depth + (-BASELINE, 0, 0)
UNITS = 0.0001  # m per Z16 unit (not the usual 0.001, so the scale is really applied)
Z_TABLE, Z_BOX = 0.8, 0.6
BOX = (-0.05, 0.05, -0.04, 0.04)  # box top extent in the depth camera frame (x0, x1, y0, y1), m


def _realsense():
    """pyrealsense2, skipping only where no wheel exists for this platform."""
    import importlib.util
    if importlib.util.find_spec("pyrealsense2") is None:
        pytest.skip("pyrealsense2 is not installed: PyPI has no wheel for this platform, so the "
                    "RealSense SDK tests are skipped")
    try:
        import pyrealsense2
    except ImportError as exc:  # the wheel is there, a system library it loads is not
        pytest.fail(f"pyrealsense2 is installed but cannot load ({exc}): install its system "
                    "library with `sudo apt-get install -y libusb-1.0-0` (make test does it as "
                    "root)", pytrace=False)
    return pyrealsense2


def _box_columns(fx, cx, dx):
    """Pixel columns (u0, u1) where the box top projects in a camera shifted by dx."""
    return fx * (BOX[0] + dx) / Z_BOX + cx, fx * (BOX[1] + dx) / Z_BOX + cx


class SyntheticD435:
    """A software_device with a depth and a colour sensor looking at a box on a table; each
    call pushes one synthetic depth + colour pair through the SDK and returns them as one
    frameset, composed by an SDK processing block (``rs.syncer`` pairs software frames only
    when they arrive within a few frame periods, which a loaded machine does not promise)."""

    def __init__(self, rs):
        self.rs = rs
        self.dev = rs.software_device()
        self.sensors = [self.dev.add_sensor("Depth"), self.dev.add_sensor("Color")]
        self.profiles = [self._stream(rs.stream.depth, rs.format.z16, 2, DEPTH_K, 0),
                         self._stream(rs.stream.color, rs.format.rgb8, 3, COLOR_K, 1)]
        self.sensors[0].add_read_only_option(rs.option.depth_units, UNITS)
        ex = rs.extrinsics()
        ex.rotation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
        ex.translation = [-BASELINE, 0.0, 0.0]
        self.profiles[0].register_extrinsics_to(self.profiles[1], ex)
        self.queues = [rs.frame_queue(4, True), rs.frame_queue(4, True)]
        for sensor, profile, queue in zip(self.sensors, self.profiles, self.queues, strict=True):
            sensor.open(profile)
            sensor.start(queue)
        self.out = rs.frame_queue(4, True)
        self.compose = rs.processing_block(self._compose)
        self.compose.start(self.out)
        self.depth, self.color = self._images()
        self.pushed: list[float] = []

    def _stream(self, kind, fmt, bpp, k, uid):
        rs = self.rs
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = kind, 0, uid
        vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = W, H, 30, bpp, fmt
        i = rs.intrinsics()
        i.width, i.height = W, H
        i.fx, i.fy, i.ppx, i.ppy = k
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        vs.intrinsics = i
        sensor = self.sensors[0 if kind == rs.stream.depth else 1]
        return sensor.add_video_stream(vs)

    @staticmethod
    def _images():
        fx, fy, cx, cy = DEPTH_K
        u, v = np.meshgrid(np.arange(W), np.arange(H))
        x, y = (u - cx) / fx * Z_BOX, (v - cy) / fy * Z_BOX  # the ray at the box top's depth
        on_box = (x >= BOX[0]) & (x <= BOX[1]) & (y >= BOX[2]) & (y <= BOX[3])
        depth = np.where(on_box, Z_BOX, Z_TABLE) / UNITS
        fx, fy, cx, cy = COLOR_K
        xc, yc = (u - cx) / fx * Z_BOX + BASELINE, (v - cy) / fy * Z_BOX
        red = (xc >= BOX[0]) & (xc <= BOX[1]) & (yc >= BOX[2]) & (yc <= BOX[3])
        color = np.full((H, W, 3), 90, np.uint8)
        color[red] = (200, 30, 20)
        return np.round(depth).astype(np.uint16), color

    def _push(self, k, image, bpp, ts):
        rs = self.rs
        f = rs.software_video_frame()
        f.pixels = image.copy()
        f.bpp = bpp
        f.stride = bpp * W
        f.timestamp = ts
        f.domain = rs.timestamp_domain.system_time
        f.frame_number = len(self.pushed)
        f.profile = self.profiles[k].as_video_stream_profile()
        self.sensors[k].on_video_frame(f)

    def _compose(self, depth, source):
        color = self.queues[1].wait_for_frame(2000)
        source.frame_ready(source.allocate_composite_frame([depth, color]))

    def __call__(self, timeout_ms):
        ts = time.time() * 1000.0  # ms, as the SDK's timestamps
        self._push(0, self.depth, 2, ts)
        self._push(1, self.color, 3, ts + 0.5)
        self.pushed.append(ts + 0.5)
        self.compose.invoke(self.queues[0].wait_for_frame(int(timeout_ms)))
        return self.out.wait_for_frame(int(timeout_ms)).as_frameset()

    def close(self):
        for sensor in self.sensors:
            sensor.stop()
            sensor.close()


def test_realsense_sdk_frames_units_alignment_intrinsics_and_timestamp():
    rs = _realsense()
    source = SyntheticD435(rs)
    try:
        c = cam.RealSenseCamera(CameraConfig(width=W, height=H, warmup_frames=2,
                                             max_depth=2.0),
                                T_base_cam=POSE, frame_source=source)
        with c:
            f = c.read()
    finally:
        source.close()
    # intrinsics: the colour stream's, since depth is aligned to colour
    K = f.intrinsics
    assert (K.width, K.height) == (W, H)
    np.testing.assert_allclose([K.fx, K.fy, K.cx, K.cy], COLOR_K, rtol=1e-6)  # float32 in SDK
    assert c.depth_scale == pytest.approx(UNITS, rel=1e-6)  # float32 option in the SDK
    # the colour image is passed through untouched
    np.testing.assert_array_equal(f.color, source.color)
    # depth units applied: only the two scene depths (or 0 where the SDK has no depth)
    d = f.depth
    levels = np.array([0.0, Z_BOX, Z_TABLE])
    assert np.abs(d[..., None] - levels).min(axis=-1).max() < 1e-5
    # alignment: the box top lands where it projects in the colour camera, not where it is
    # in the raw depth image (the two differ by about 5 px on the left edge)
    u0, u1 = _box_columns(COLOR_K[0], COLOR_K[2], -BASELINE)
    raw0, _ = _box_columns(DEPTH_K[0], DEPTH_K[2], 0.0)
    assert abs(u0 - raw0) > 4
    row = d[int(round(COLOR_K[3]))]
    box_cols = np.flatnonzero(np.abs(row - Z_BOX) < 1e-4)
    assert box_cols.min() == pytest.approx(u0, abs=1.5)
    assert box_cols.max() == pytest.approx(u1, abs=1.5)
    # inside the box the aligned depth is the box, away from its edges the table
    red = np.all(f.color == (200, 30, 20), axis=2)
    inner = red & np.roll(red, 2, 0) & np.roll(red, -2, 0) & np.roll(red, 2, 1) & \
        np.roll(red, -2, 1)
    np.testing.assert_allclose(d[inner], Z_BOX, atol=1e-4)
    far = ~red
    for s in (-3, 3):
        far &= ~np.roll(red, s, 1) & ~np.roll(red, s, 0)
    np.testing.assert_allclose(d[far & (d > 0)], Z_TABLE, atol=1e-4)
    assert (d[far] > 0).mean() > 0.95
    # the frame's own timestamp (ms in the SDK), in seconds
    assert len(source.pushed) == 3  # warm-up (2) + the read
    assert f.timestamp * 1000.0 == pytest.approx(source.pushed[-1], abs=1e-3)
    assert "system_time" in f.meta["timestamp_domain"]
