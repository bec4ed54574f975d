"""Network-input normalisation: hand-computed values, both modes, numpy and torch alike."""

from __future__ import annotations

import numpy as np
import pytest

from pushgrasp.perception.heightmap import Heightmaps
from pushgrasp.perception.normalize import (
    NormalizationConfig,
    normalize_color,
    normalize_depth,
    normalize_heightmaps,
)


def _image(seed: int = 0):
    rng = np.random.default_rng(seed)
    color = rng.integers(0, 256, (224, 224, 3), dtype=np.uint8)
    height = rng.uniform(0.0, 0.1, (224, 224)).astype(np.float32)
    return color, height


def test_fixed_mode_uses_imagenet_and_vpg_constants():
    color = np.zeros((2, 2, 3), np.uint8)
    color[0, 0] = (255, 0, 128)
    out = normalize_color(color)
    assert out.dtype == np.float32 and out.shape == (2, 2, 3)
    np.testing.assert_allclose(
        out[0, 0],
        [(1.0 - 0.485) / 0.229, (0.0 - 0.456) / 0.224, (128 / 255 - 0.406) / 0.225],
        rtol=1e-6,
    )
    np.testing.assert_allclose(out[1, 1], [-0.485 / 0.229, -0.456 / 0.224, -0.406 / 0.225], 1e-6)
    depth = normalize_depth(np.array([[0.01, 0.04], [0.0, 0.1]], np.float32))
    np.testing.assert_allclose(depth, [[0.0, 1.0], [-1.0 / 3.0, 3.0]], rtol=1e-6)


def test_per_image_mode_gives_zero_mean_unit_std_per_channel():
    cfg = NormalizationConfig(mode="per_image")
    color, height = _image()
    c, d = normalize_heightmaps(Heightmaps(color, height, np.ones((224, 224), bool)), cfg)
    np.testing.assert_allclose(c.mean(axis=(0, 1)), 0.0, atol=1e-5)
    np.testing.assert_allclose(c.std(axis=(0, 1)), 1.0, atol=1e-4)
    assert abs(d.mean()) < 1e-5 and abs(d.std() - 1.0) < 1e-4
    blank = normalize_depth(np.zeros((4, 4), np.float32), cfg)  # no division by zero
    assert np.all(np.isfinite(blank)) and np.all(blank == 0)


def test_channels_first_and_batches():
    color, _ = _image(1)
    chw = np.moveaxis(color, -1, 0)[None]  # (1, 3, H, W)
    np.testing.assert_allclose(
        normalize_color(chw, channel_axis=1)[0], np.moveaxis(normalize_color(color), -1, 0), 1e-6
    )


def test_torch_tensors_match_numpy():
    torch = pytest.importorskip("torch")
    color, height = _image(2)
    for mode in ("fixed", "per_image"):
        cfg = NormalizationConfig(mode=mode)
        tc = normalize_color(torch.from_numpy(color), cfg)
        td = normalize_depth(torch.from_numpy(height), cfg)
        assert isinstance(tc, torch.Tensor) and tc.dtype == torch.float32
        np.testing.assert_allclose(tc.numpy(), normalize_color(color, cfg), atol=1e-4)
        np.testing.assert_allclose(td.numpy(), normalize_depth(height, cfg), atol=1e-4)


def test_bad_config_is_named():
    with pytest.raises(ValueError, match="normalize.mode"):
        normalize_depth(np.zeros((2, 2)), NormalizationConfig(mode="minmax"))
    with pytest.raises(ValueError, match="std"):
        normalize_depth(np.zeros((2, 2)), NormalizationConfig(depth_std=0.0))
    with pytest.raises(ValueError, match="3 channels"):
        normalize_color(np.zeros((2, 2, 4), np.uint8))
