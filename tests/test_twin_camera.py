"""The twin's D435: MuJoCo renders served by a pyrealsense2 software_device and read by the real
adapter, ``RealSenseCamera``, through the SDK (profiles, align, depth units, timestamps)."""

from __future__ import annotations

import os
import threading
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("pyrealsense2")

from pushgrasp.hal.interfaces import CameraIntrinsics, HardwareError, HardwareTimeout  # noqa: E402
from pushgrasp.hal.real.camera import RealSenseCamera  # noqa: E402
from pushgrasp.hal.real.config import CameraConfig  # noqa: E402
from pushgrasp.hal.sim import SimConfig, SimWorld  # noqa: E402
from pushgrasp.hal.twin.camera import StateCopyCamera, TwinCamera, depth_to_z16  # noqa: E402
from pushgrasp.perception.heightmap import heightmaps  # noqa: E402
from pushgrasp.workspace import Workspace  # noqa: E402

UNIT = 0.001  # m, the twin's Z16 unit (a stock D435's)


class ManualClock:
    """The twin's clock, set by the test (seconds)."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def world() -> SimWorld:
    w = SimWorld(SimConfig(), seed=0)
    w.scene.reset(6, np.random.default_rng(3))
    return w


def _adapter(twin: TwinCamera, world: SimWorld, **cfg) -> RealSenseCamera:
    cfg.setdefault("warmup_frames", 1)
    return RealSenseCamera(CameraConfig(**cfg), T_base_cam=world.camera.true_pose,
                           frame_source=twin)


def _edges(height: np.ndarray, step: float = 0.003) -> np.ndarray:
    """Cells whose 3 x 3 neighbourhood spans more than ``step`` of height (object edges)."""
    k = np.ones((3, 3), np.uint8)
    return (cv2.dilate(height, k) - cv2.erode(height, k)) > step


def _assert_aligned_depth_is_the_render_quantised(aligned: np.ndarray, render: np.ndarray,
                                                  unit: float) -> None:
    """Every depth ``rs.align`` wrote is the render's depth rounded to ``unit`` (within half a
    unit) at that pixel or at one of its 8 neighbours (align fills the rectangle a depth pixel
    covers with the nearest depth), and almost all are the pixel's own."""
    tol = 0.5 * unit + 1e-6  # + the float32 product of Z16 and the units
    hit = aligned > 0
    assert hit.mean() > 0.9
    near = np.zeros_like(hit)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= np.abs(aligned - np.roll(render, (dy, dx), axis=(0, 1))) <= tol
    inner = np.zeros_like(hit)
    inner[1:-1, 1:-1] = True
    assert near[hit & inner].all()
    own = np.abs(aligned - render) <= tol
    assert own[hit].mean() > 0.95


def test_heightmap_through_the_sdk_equals_the_sim_cameras_within_depth_quantisation(world):
    twin = TwinCamera(world.camera, clock=ManualClock())
    try:
        with _adapter(twin, world) as cam:
            frame = cam.read()
    finally:
        twin.close()
    truth = world.camera.read()
    ws = Workspace()
    hm_sim, hm_twin = heightmaps(truth, ws), heightmaps(frame, ws)
    assert hm_sim.height.max() > 0.02, "the scene must have objects in the workspace"
    dh = np.abs(hm_twin.height - hm_sim.height)
    flat = ~_edges(hm_sim.height, step=UNIT)  # table and block tops
    # half a 1 mm unit of depth, times the ray's height-per-depth (< 1.1 off-axis), plus
    # align's pick of a neighbouring row on the table's depth slope (0.1 mm a row)
    assert dh[flat].max() <= 0.6 * UNIT
    assert flat.mean() > 0.9
    assert np.median(dh) > 0, "depth must really be quantised (a bypass would be exact)"
    # rs.align dilates nearer surfaces by up to a pixel and leaves pixel holes: on edges and
    # slopes a cell's highest pixel may move or go missing; those cells are few
    assert (dh > UNIT).sum() < 0.002 * dh.size
    # colour travels unchanged; depth is the render's, rounded to the unit, where align wrote it
    np.testing.assert_array_equal(frame.color, truth.color)
    _assert_aligned_depth_is_the_render_quantised(frame.depth, truth.depth, UNIT)


def test_intrinsics_read_from_the_profile_are_the_renders_and_units_apply(world):
    twin = TwinCamera(world.camera, clock=ManualClock(), depth_units=0.0001)
    try:
        with _adapter(twin, world) as cam:
            frame = cam.read()
            assert cam.intrinsics == world.camera.intrinsics == frame.intrinsics
            assert (cam.intrinsics.width, cam.intrinsics.height) == (640, 480)
            assert cam.depth_scale == pytest.approx(0.0001, rel=1e-6)  # read from the frame
        truth = world.camera.read()
        _assert_aligned_depth_is_the_render_quantised(frame.depth, truth.depth, 0.0001)
        ok = frame.depth > 0
        off_mm = np.abs(frame.depth[ok] * 1e3 - np.rint(frame.depth[ok] * 1e3)) > 0.02
        assert off_mm.mean() > 0.5, "0.1 mm units must give depths between whole millimetres"
    finally:
        twin.close()


def test_a_source_rendering_other_intrinsics_than_served_is_refused(world):
    class Drifted:
        intrinsics = world.camera.intrinsics

        def read(self):
            f = world.camera.read()
            K = f.intrinsics
            object.__setattr__(f, "intrinsics", CameraIntrinsics(
                K.width, K.height, K.fx + 1.0, K.fy + 1.0, K.cx, K.cy))
            return f

    twin = TwinCamera(Drifted(), clock=ManualClock())
    try:
        with pytest.raises(HardwareError, match="renders with"):
            twin(500)
    finally:
        twin.close()


def test_timestamps_follow_the_twin_clock_one_render_per_read(world):
    clock = ManualClock(7.0)
    twin = TwinCamera(world.camera, clock=clock)
    try:
        with _adapter(twin, world, warmup_frames=2) as cam:
            assert twin.renders == 2
            stamps = []
            for t in (12.25, 12.5, 40.0):
                clock.t = t
                stamps.append(cam.read().timestamp)
            assert twin.renders == 5  # one render per observation, nothing streams meanwhile
        assert stamps == pytest.approx([12.25, 12.5, 40.0], abs=1e-6)
        assert twin.timestamps[-3:] == pytest.approx([12250.0, 12500.0, 40000.0])
    finally:
        twin.close()


def test_a_stream_that_stops_is_a_hardware_timeout_then_recovers(world):
    clock = ManualClock()
    twin = TwinCamera(world.camera, clock=clock)
    try:
        with _adapter(twin, world, timeout_ms=300) as cam:
            twin.stop_frames(2.0)
            t0 = time.monotonic()
            with pytest.raises(HardwareTimeout, match="no frame within 300 ms"):
                cam.read()
            assert time.monotonic() - t0 >= 0.29  # the SDK waited out its timeout
            clock.t += 1.0
            with pytest.raises(HardwareTimeout):
                cam.read()  # still inside the 2 s stop
            clock.t += 1.0
            assert cam.read().timestamp == pytest.approx(clock.t)  # frames flow again
    finally:
        twin.close()


def test_a_stop_shorter_than_the_wait_is_ridden_out(world):
    start = time.monotonic()
    twin = TwinCamera(world.camera, clock=lambda: 10.0 * (time.monotonic() - start))
    try:
        with _adapter(twin, world, timeout_ms=2000) as cam:
            twin.stop_frames(2.0)  # 0.2 s of wall time at 10x
            frame = cam.read()
        assert frame.timestamp >= 2.0
    finally:
        twin.close()


def test_depth_to_z16_rounds_to_units_and_keeps_unknown_at_zero():
    d = np.array([[0.0, np.nan, 0.8004, 0.8006], [np.inf, -1.0, 70.0, 0.0005]])
    np.testing.assert_array_equal(depth_to_z16(d, 0.001), [[0, 0, 800, 801], [0, 0, 0, 0]])
    assert depth_to_z16(d, 0.001).dtype == np.uint16
    with pytest.raises(HardwareError, match="depth units"):
        depth_to_z16(d, 0.0)


def test_state_copy_camera_renders_the_world_and_holds_the_lock_only_to_copy(monkeypatch):
    world = SimWorld(SimConfig(), seed=1)
    world.scene.reset(3, np.random.default_rng(5))
    lock = threading.Lock()
    cam = StateCopyCamera(world, lock)
    held_while_rendering = []
    render = mujoco.Renderer.render

    def spy(self, *args, **kwargs):
        held_while_rendering.append(lock.locked())
        return render(self, *args, **kwargs)

    monkeypatch.setattr(mujoco.Renderer, "render", spy)
    for _ in range(2):  # the second scene rebuilds the model: the copy must follow it
        frame, truth = cam.read(), world.camera.read()
        np.testing.assert_array_equal(frame.color, truth.color)
        np.testing.assert_array_equal(frame.depth, truth.depth)
        np.testing.assert_allclose(cam.true_pose, world.camera.true_pose)
        world.scene.reset(5, np.random.default_rng(6))
    assert len(held_while_rendering) == 8 and not any(held_while_rendering)
