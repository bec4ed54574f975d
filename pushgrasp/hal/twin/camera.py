"""The twin's D435: a ``pyrealsense2.software_device`` fed by MuJoCo renders, rendered on demand.

``TwinCamera(source, clock)`` is a frame source for
:class:`pushgrasp.hal.real.camera.RealSenseCamera` (its ``frame_source``), which then reads the
twin through the SDK's own frame path, exactly as it reads a D435::

    twin_cam = TwinCamera(sim_world.camera, clock=controller_clock)
    camera = RealSenseCamera(real_cfg.camera, frame_source=twin_cam)

What the device serves:

- **Intrinsics.** Both streams (depth Z16 and colour RGB8, 640 x 480 at the configured size)
  carry in their stream profiles the intrinsics of ``source``, the camera whose renders fill
  them (``SimCamera``: fx = fy from ``robot.camera.fy``, principal point at the image centre), so
  the intrinsics ``RealSenseCamera`` reads from the colour profile are those the pixels were made
  with. The depth-to-colour extrinsics are the identity (one render makes both images). Even
  so ``rs.align`` is not an identity: it fills the colour-image rectangle each depth pixel
  covers with the nearest depth, so an edge pixel may take its nearer neighbour's depth, and a
  few per cent of pixels (a whole row here and there) get none; ``RealSenseCamera``'s heightmap
  then differs from ``SimCamera``'s on object edges and slopes, as a D435's does.
- **Depth.** Z16 in the depth sensor's ``depth_units`` (a read-only option, 0.001 m as a stock
  D435): ``round(depth_m / units)``; 0 stays 0 (no return), readings beyond the Z16 range become 0.
- **Time.** Each frame is stamped ``clock() * 1000`` ms in the ``hardware_clock`` domain: the
  twin's clock (a callable in seconds; the controller's scaled clock), not the host's.
- **On demand.** Nothing streams at 30 Hz: each call (``RealSenseCamera`` waiting for a frame)
  renders ``source`` once, pushes depth and colour through the two software sensors, and returns
  the SDK frameset. One render per observation, in the caller's process (a software_device lives
  in the process that created it).
- **Pairing.** Depth and colour are joined into one frameset by an SDK processing block
  (``allocate_composite_frame``), not by ``rs.syncer``: with frames pushed on demand, the syncer
  of pyrealsense2 2.59 (which expects a steady 30 Hz stream) released depth and colour as
  separate single-frame sets in most calls (measured: pairs in 3 of 14 calls with gaps of
  0.1 ms to 40 s between frames). The frames still are SDK frames of the two sensors' profiles;
  alignment and depth units are the SDK's.
- **A stopped stream** (``stop_frames(duration)``, a fault for tests): no frame is pushed until
  ``duration`` s of the twin's clock have passed. A wait that ends inside the stop gets nothing,
  and the SDK's own wait raises, as a D435 that stops sending does; ``RealSenseCamera`` turns that
  into ``HardwareTimeout``. A stop that ends before the wait times out is ridden out.

``lock``: a context manager held around each ``source.read()`` (a source that shares MuJoCo
state with a thread that steps it). The twin's cell passes instead a :class:`StateCopyCamera`:
``SimCamera`` renders of a copy of the MuJoCo state taken under the controller's lock, so the
controller's loop waits for a ``mj_copyData``, not for a whole render.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from types import ModuleType

import mujoco
import numpy as np

from pushgrasp.hal.interfaces import Camera, CameraIntrinsics, HardwareError, RGBDFrame
from pushgrasp.hal.real.camera import import_realsense
from pushgrasp.hal.sim.devices import SimCamera

__all__ = ["TwinCamera", "StateCopyCamera", "DEPTH_UNITS", "depth_to_z16",
           "require_true_render"]

DEPTH_UNITS = 0.001  # m per Z16 unit, a stock D435's depth_units
FPS = 30  # the profile's nominal rate (the D435's); frames are made on demand
Z16_MAX = 65535
_POLL_S = 0.002  # s between looks at the clock while a stopped stream is waited out


def depth_to_z16(depth_m: np.ndarray, units: float) -> np.ndarray:
    """Planar depth (m, 0 or NaN where unknown) -> Z16 device units (0 = no return)."""
    if not units > 0:
        raise HardwareError(f"depth units must be > 0 m/unit, got {units}")
    z = np.divide(depth_m, units, dtype=np.float64)  # one pass each, in place: few GIL holds
    np.rint(z, out=z)
    z[~((z > 0) & (z <= Z16_MAX))] = 0  # unknown (NaN, <= 0) or beyond the Z16 range: none
    return z.astype(np.uint16)


def require_true_render(world) -> None:
    """A ``ValueError`` if ``world``'s MuJoCo camera applies a pose file: the twin's renders are
    the truth; a calibrated pose belongs to the SDK camera (``robot.real.camera.pose_file``)."""
    pose_file = getattr(world.cfg.camera, "pose_file", None)
    if pose_file is not None:
        raise ValueError("the twin's MuJoCo camera renders the truth: leave its "
                         "camera.pose_file null (the calibrated pose belongs to the SDK camera, "
                         f"robot.real.camera.pose_file), got {pose_file}")


class _StateCopy:
    """What ``SimCamera`` reads of a world (model, data, camera config and id), with ``data`` a
    private copy of the world's state."""

    def __init__(self, world) -> None:
        self.world = world
        self.cfg = world.cfg
        self.camera_id = world.camera_id
        self.model = world.model
        self.data = mujoco.MjData(self.model)

    def take(self) -> None:
        """Copy the world's current state (call it under the lock of the thread stepping it)."""
        w = self.world
        w.sync()
        if self.model is not w.model:  # the scene rebuilt the model
            self.model, self.data = w.model, mujoco.MjData(w.model)
            self.camera_id = w.camera_id
        mujoco.mj_copyData(self.data, self.model, w.data)

    def sync(self) -> None:
        """The copy was taken after ``world.sync()``: nothing to recompute."""


class StateCopyCamera(Camera):
    """``SimCamera`` rendering a copy of ``world``'s MuJoCo state taken under ``lock``: the
    lock is held for the copy only, never for the render."""

    def __init__(self, world, lock: contextlib.AbstractContextManager,
                 rng: np.random.Generator | None = None) -> None:
        require_true_render(world)
        self._copy = _StateCopy(world)
        self._lock = lock
        self._camera = SimCamera(self._copy, rng if rng is not None
                                 else np.random.default_rng(world.seed))

    def connect(self) -> None:
        self._camera.connect()

    def disconnect(self) -> None:
        self._camera.disconnect()

    @property
    def is_connected(self) -> bool:
        return self._camera.is_connected

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._camera.intrinsics

    @property
    def pose(self) -> np.ndarray:
        return self.true_pose

    @property
    def true_pose(self) -> np.ndarray:
        """The camera's true ``T_base_cam`` in the world (as of the last copy)."""
        with self._lock:
            self._copy.take()
        return self._camera.true_pose

    def read(self) -> RGBDFrame:
        with self._lock:
            self._copy.take()
        return self._camera.read()


class TwinCamera:
    """A D435 as a ``software_device`` whose frames are renders of ``source`` (see module
    docstring). Call it (``timeout_ms -> rs.frameset``) as a ``RealSenseCamera.frame_source``."""

    def __init__(self, source: Camera, clock: Callable[[], float] = time.monotonic,
                 depth_units: float = DEPTH_UNITS, lock: contextlib.AbstractContextManager |
                 None = None, rs: ModuleType | None = None) -> None:
        if not depth_units > 0:
            raise ValueError(f"depth_units must be > 0 m per unit, got {depth_units}")
        self.source = source
        self.clock = clock
        self.depth_units = float(depth_units)
        self._lock = lock if lock is not None else contextlib.nullcontext()
        self._rs = rs or import_realsense()
        self.intrinsics: CameraIntrinsics = source.intrinsics
        self.renders = 0  # frames rendered and pushed
        self.timestamps: list[float] = []  # ms, each pushed frame's SDK timestamp
        self._stopped_until = -np.inf
        self._guard = threading.Lock()  # one caller at a time through the sensors
        self._open()

    # -- the software device ---------------------------------------------------------------
    def _open(self) -> None:
        rs = self._rs
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, "Intel RealSense D435 (digital twin)")
        self.device.register_info(rs.camera_info.serial_number, "twin")
        self._depth_sensor = self.device.add_sensor("Stereo Module")
        self._color_sensor = self.device.add_sensor("RGB Camera")
        self._depth_profile = self._add_stream(self._depth_sensor, rs.stream.depth,
                                               rs.format.z16, 2, 0)
        self._color_profile = self._add_stream(self._color_sensor, rs.stream.color,
                                               rs.format.rgb8, 3, 1)
        self._depth_sensor.add_read_only_option(rs.option.depth_units, self.depth_units)
        same_place = rs.extrinsics()  # both images come from one render: identity
        same_place.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        same_place.translation = [0.0, 0.0, 0.0]
        self._depth_profile.register_extrinsics_to(self._color_profile, same_place)
        self._queues = (rs.frame_queue(2, True), rs.frame_queue(2, True))
        self._out = rs.frame_queue(2, True)
        self._compose = rs.processing_block(self._pair)
        self._compose.start(self._out)
        self._streaming = []
        for sensor, profile, queue in zip((self._depth_sensor, self._color_sensor),
                                          (self._depth_profile, self._color_profile),
                                          self._queues, strict=True):
            sensor.open(profile)
            sensor.start(queue)
            self._streaming.append(sensor)

    def _add_stream(self, sensor, kind, fmt, bpp: int, uid: int):
        rs, K = self._rs, self.intrinsics
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = kind, 0, uid
        vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = K.width, K.height, FPS, bpp, fmt
        i = rs.intrinsics()
        i.width, i.height = K.width, K.height
        i.fx, i.fy, i.ppx, i.ppy = K.fx, K.fy, K.cx, K.cy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        vs.intrinsics = i
        return sensor.add_video_stream(vs)

    def _pair(self, depth, source) -> None:
        """Processing block: the depth frame just pushed + its colour frame -> one frameset."""
        color = self._queues[1].wait_for_frame(1000)
        source.frame_ready(source.allocate_composite_frame([depth, color]))

    def _push(self, sensor, profile, image: np.ndarray, bpp: int, ts_ms: float) -> None:
        f = self._rs.software_video_frame()
        f.pixels = np.ascontiguousarray(image)
        f.bpp = bpp
        f.stride = bpp * self.intrinsics.width
        f.timestamp = ts_ms
        f.domain = self._rs.timestamp_domain.hardware_clock
        f.frame_number = self.renders
        f.profile = profile.as_video_stream_profile()
        sensor.on_video_frame(f)

    # -- frames ----------------------------------------------------------------------------
    def stop_frames(self, duration: float) -> None:
        """Fault injection: send no frame for the next ``duration`` s of the twin's clock."""
        if not duration >= 0:
            raise ValueError(f"stop_frames duration must be >= 0 s, got {duration}")
        self._stopped_until = self.clock() + float(duration)

    @property
    def stopped(self) -> bool:
        return self.clock() < self._stopped_until

    def render(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(RGB8 (H, W, 3), Z16 (H, W), timestamp ms) of one render of the source, now."""
        with self._lock:
            ts = float(self.clock()) * 1000.0  # the state the source renders is taken now
            frame = self.source.read()
        K = self.intrinsics
        if frame.intrinsics != K:
            raise HardwareError(f"twin camera: the source renders with {frame.intrinsics}, but "
                                f"the device serves {K}; build the TwinCamera after the camera "
                                "is configured")
        return frame.color, depth_to_z16(frame.depth, self.depth_units), ts

    def __call__(self, timeout_ms: int):
        """Render once, push depth and colour, return the SDK frameset (``rs.frameset``).

        Raises ``RuntimeError`` (the SDK's) when no frame comes within ``timeout_ms``."""
        with self._guard:
            deadline = time.monotonic() + max(0, int(timeout_ms)) / 1000.0
            while self.stopped and time.monotonic() < deadline:
                time.sleep(_POLL_S)
            if not self.stopped:
                color, z16, ts = self.render()
                self._push(self._depth_sensor, self._depth_profile, z16, 2, ts)
                self._push(self._color_sensor, self._color_profile, color, 3, ts)
                self.renders += 1
                self.timestamps.append(ts)
                self._compose.invoke(self._queues[0].wait_for_frame(int(timeout_ms)))
            # a stopped stream has pushed nothing: the SDK's wait runs out and raises
            left_ms = max(1, int(round((deadline - time.monotonic()) * 1000.0)))
            return self._out.wait_for_frame(left_ms).as_frameset()

    wait_for_frames = __call__

    @property
    def true_pose(self) -> np.ndarray:
        """The renders' camera pose (the twin knows its truth): ``source.true_pose``, or
        ``source.pose`` for a source without a separate truth."""
        return np.asarray(getattr(self.source, "true_pose", self.source.pose), dtype=float)

    def close(self) -> None:
        """Stop and close the two sensors; idempotent."""
        while self._streaming:
            sensor = self._streaming.pop()
            with contextlib.suppress(RuntimeError):
                sensor.stop()
                sensor.close()
