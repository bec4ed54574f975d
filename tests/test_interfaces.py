"""The hardware contract validates its data and gives every device context-manager use."""

import numpy as np
import pytest

from pushgrasp.hal.interfaces import (
    CameraIntrinsics,
    Device,
    HardwareError,
    HardwareTimeout,
    NotConnected,
    OutOfWorkspace,
    ProtectiveStop,
    RGBDFrame,
)


def test_intrinsics_matrix():
    k = CameraIntrinsics(640, 480, 615.0, 616.0, 320.5, 240.5)
    assert np.allclose(k.matrix, [[615.0, 0, 320.5], [0, 616.0, 240.5], [0, 0, 1]])
    with pytest.raises(ValueError, match="focal"):
        CameraIntrinsics(640, 480, 0.0, 616.0, 320.0, 240.0)


def test_frame_checks_shapes_and_types():
    k = CameraIntrinsics(4, 3, 2.0, 2.0, 2.0, 1.5)
    color = np.zeros((3, 4, 3), np.uint8)
    depth = np.ones((3, 4), np.float32)
    RGBDFrame(color, depth, k, np.eye(4))
    with pytest.raises(ValueError, match="depth"):
        RGBDFrame(color, depth.astype(np.float64), k, np.eye(4))
    with pytest.raises(ValueError, match="color"):
        RGBDFrame(color[:, :, :2], depth, k, np.eye(4))
    with pytest.raises(ValueError, match="T_base_cam"):
        RGBDFrame(color, depth, k, np.eye(3))


def test_error_family():
    for cls in (HardwareTimeout, ProtectiveStop, OutOfWorkspace, NotConnected):
        assert issubclass(cls, HardwareError)


def test_context_manager_connects_and_disconnects():
    class Probe(Device):
        def __init__(self):
            self.calls = []

        def connect(self):
            self.calls.append("connect")

        def disconnect(self):
            self.calls.append("disconnect")

        @property
        def is_connected(self):
            return self.calls[-1:] == ["connect"]

    probe = Probe()
    with pytest.raises(RuntimeError):
        with probe as p:
            assert p.is_connected
            raise RuntimeError("boom")
    assert probe.calls == ["connect", "disconnect"]
