"""``RealSenseCamera``: an Intel RealSense D435 as a :class:`~pushgrasp.hal.interfaces.Camera`.

``pyrealsense2`` is the optional extra ``real`` (``pip install 'pushgrasp[real]'``) and is
imported only in :meth:`RealSenseCamera.connect`. Colour (RGB8) and depth (Z16) streams at the
configured size and rate; depth is aligned to colour (``rs.align``), so one set of intrinsics,
read from the device's colour stream profile, serves both; the depth scale (m per unit) is read
from the device's depth sensor. The first ``warmup_frames`` frames are dropped so auto-exposure
settles. Depth readings of 0 (no return) or beyond ``max_depth`` become 0 ("unknown", as
``RGBDFrame`` documents). Depth in metres is the raw Z16 value times the depth frame's own units
(``depth_frame.get_units()``, the sensor's ``depth_units`` option, 0.001 m on a stock D435).
``RGBDFrame.timestamp`` is the colour frame's SDK timestamp in seconds (``get_timestamp()`` / 1000,
its domain in ``meta["timestamp_domain"]``), not the time the host read it.

``frame_source`` replaces the device pipeline by any callable ``timeout_ms -> frameset`` (for
example ``rs.syncer().wait_for_frames`` fed by an ``rs.software_device``): the frames then take
the SDK's own path (alignment, units, profiles) without a camera; intrinsics are read from the
first frameset's colour stream profile.

The camera pose ``T_base_cam`` and a depth correction factor come from ``camera.pose_file``,
written by ``pushgrasp-calibrate`` and read by :func:`pushgrasp.hal.camera_pose.load_camera_pose`
(its JSON, ``.npy``, or VPG's 4x4 ``camera_pose.txt``); depth in metres is the device's units
times its depth scale times the file's ``depth_scale``.
The D435's colour stream is treated as undistorted (its Brown-Conrady coefficients are zero on
the stock firmware); intrinsics are the device's ``fx, fy, ppx, ppy``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType

import numpy as np

from pushgrasp.hal.camera_pose import load_camera_pose
from pushgrasp.hal.interfaces import (
    Camera,
    CameraIntrinsics,
    HardwareError,
    HardwareTimeout,
    NotConnected,
    RGBDFrame,
)
from pushgrasp.hal.real.config import CameraConfig

INSTALL_HINT = "pip install 'pushgrasp[real]'"


def import_realsense() -> ModuleType:
    """The ``pyrealsense2`` module, or a :class:`HardwareError` saying how to install it."""
    try:
        return importlib.import_module("pyrealsense2")
    except ImportError as exc:
        raise HardwareError(
            f"the RealSense camera needs pyrealsense2, which is not installed ({exc}): "
            f"{INSTALL_HINT}"
        ) from None


def frames_to_rgbd(color: np.ndarray, depth_raw: np.ndarray, depth_scale: float,
                   intrinsics: CameraIntrinsics, T_base_cam: np.ndarray, timestamp: float = 0.0,
                   max_depth: float = float("inf"), meta: dict | None = None) -> RGBDFrame:
    """Raw aligned frames (RGB8 (H, W, 3) and Z16 (H, W)) -> :class:`RGBDFrame` (depth in m,
    0 where unknown or beyond ``max_depth``)."""
    color = np.ascontiguousarray(color, dtype=np.uint8)
    depth_raw = np.asarray(depth_raw)
    if depth_raw.ndim != 2:
        raise HardwareError(f"depth frame must be 2-D, got shape {depth_raw.shape}")
    if not depth_scale > 0:
        raise HardwareError(f"depth scale must be > 0 m/unit, got {depth_scale}")
    depth = depth_raw.astype(np.float32) * np.float32(depth_scale)
    depth[(depth > max_depth) | ~np.isfinite(depth)] = 0.0
    return RGBDFrame(color=color, depth=depth, intrinsics=intrinsics,
                     T_base_cam=np.asarray(T_base_cam, dtype=np.float64), timestamp=timestamp,
                     meta=dict(meta or {}))


class RealSenseCamera(Camera):
    """D435 through pyrealsense2 (see module docstring).

    ``T_base_cam`` overrides ``cfg.pose_file`` (e.g. while calibrating: identity), and then
    no depth correction is applied.
    """

    def __init__(self, cfg: CameraConfig | None = None, T_base_cam: np.ndarray | None = None,
                 rs: ModuleType | None = None,
                 frame_source: Callable[[int], object] | None = None) -> None:
        self.cfg = cfg or CameraConfig()
        self._T = None if T_base_cam is None else np.asarray(T_base_cam, dtype=np.float64)
        self._rs = rs
        self._frame_source = frame_source
        self._pipeline = None
        self._wait_for_frames: Callable[[int], object] | None = None
        self._align = None
        self._intrinsics: CameraIntrinsics | None = None
        self.depth_scale: float | None = None  # m per device unit, read from the device
        self.depth_correction = 1.0  # the pose file's depth_scale
        self.serial: str | None = None

    def connect(self) -> None:
        if self.is_connected:
            return
        rs = self._rs or import_realsense()
        self._load_pose()
        if self._frame_source is not None:
            self._connect_source(rs)
        else:
            self._connect_device(rs)

    def _connect_source(self, rs: ModuleType) -> None:
        self._align = rs.align(rs.stream.color)
        self._wait_for_frames = self._frame_source
        self.serial = "frame source"
        try:
            for _ in range(max(1, self.cfg.warmup_frames)):
                frames = self._align.process(self._wait())
            color = frames.get_color_frame()
            if not color:
                raise HardwareError("RealSense: the frame source gave no colour frame")
            self._intrinsics = _intrinsics(color.get_profile().as_video_stream_profile())
        except BaseException:
            self._wait_for_frames = None
            raise

    def _connect_device(self, rs: ModuleType) -> None:
        c = self.cfg
        devices = list(rs.context().query_devices())
        serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
        if not serials:
            raise HardwareError("no RealSense camera found: plug the D435 into a USB 3 port "
                                "(check with realsense-viewer)")
        if c.serial and c.serial not in serials:
            raise HardwareError(f"RealSense camera {c.serial!r} not found; connected: "
                                f"{', '.join(serials)} (robot.camera.serial)")
        config = rs.config()
        if c.serial:
            config.enable_device(c.serial)
        config.enable_stream(rs.stream.depth, c.width, c.height, rs.format.z16, c.fps)
        config.enable_stream(rs.stream.color, c.width, c.height, rs.format.rgb8, c.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise HardwareError(f"cannot start the RealSense streams {c.width}x{c.height} @ "
                                f"{c.fps} fps: {exc}") from None
        try:
            self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
            self._intrinsics = _intrinsics(
                profile.get_stream(rs.stream.color).as_video_stream_profile())
            self.serial = profile.get_device().get_info(rs.camera_info.serial_number)
            self._align = rs.align(rs.stream.color)
            self._pipeline = pipeline
            self._wait_for_frames = pipeline.wait_for_frames
            for _ in range(max(0, c.warmup_frames)):
                self._wait()
        except BaseException:
            self._pipeline = self._wait_for_frames = None
            pipeline.stop()
            raise

    def disconnect(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        self._wait_for_frames = None
        if pipeline is not None:
            try:
                pipeline.stop()
            except RuntimeError:
                pass

    @property
    def is_connected(self) -> bool:
        return self._wait_for_frames is not None

    @property
    def intrinsics(self) -> CameraIntrinsics:
        if self._intrinsics is None:
            raise NotConnected("RealSenseCamera: intrinsics are read from the device; call "
                               "connect() first")
        return self._intrinsics

    def _load_pose(self) -> np.ndarray:
        if self._T is None:
            self._T, self.depth_correction = load_camera_pose(self.cfg.pose_file)
        return self._T

    @property
    def pose(self) -> np.ndarray:
        return self._load_pose().copy()

    def _wait(self) -> object:
        wait = self._wait_for_frames
        if wait is None:
            raise NotConnected("RealSenseCamera is not connected; call connect() first")
        try:
            return wait(int(self.cfg.timeout_ms))
        except RuntimeError as exc:
            raise HardwareTimeout(f"RealSense: no frame within {self.cfg.timeout_ms} ms ({exc})"
                                  "; check the USB connection") from None

    def read(self) -> RGBDFrame:
        if not self.is_connected or self._align is None:
            raise NotConnected("RealSenseCamera is not connected; call connect() first")
        frames = self._align.process(self._wait())
        depth, color = frames.get_depth_frame(), frames.get_color_frame()
        if not depth or not color:
            raise HardwareTimeout("RealSense: incomplete frame set (no depth or colour)")
        self.depth_scale = float(depth.get_units())
        color_px, depth_px = np.asanyarray(color.get_data()), np.asanyarray(depth.get_data())
        K = self.intrinsics
        if color_px.shape[:2] != (K.height, K.width) or depth_px.shape != color_px.shape[:2]:
            raise HardwareError(f"RealSense: frames of {color_px.shape[:2]} (colour) and "
                                f"{depth_px.shape} (aligned depth) do not match the colour "
                                f"intrinsics {K.width}x{K.height}")
        return frames_to_rgbd(
            color_px, depth_px, self.depth_scale * self.depth_correction, K, self._load_pose(),
            timestamp=float(color.get_timestamp()) / 1000.0,
            max_depth=self.cfg.max_depth,
            meta={"serial": self.serial, "frame_number": int(color.get_frame_number()),
                  "timestamp_domain": str(color.get_frame_timestamp_domain())},
        )


def _intrinsics(video_stream_profile) -> CameraIntrinsics:
    i = video_stream_profile.get_intrinsics()
    return CameraIntrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy),
                            float(i.ppx), float(i.ppy))
