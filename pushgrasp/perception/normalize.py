"""Normalisation of the heightmaps fed to the Q-networks (paper section 3.4.1).

The paper: "subtracting the mean from each pixel and dividing the result by the standard
deviation". It does not say whose mean, so both readings are offered (``NormalizationConfig.mode``):

- ``"fixed"`` (default): constant mean / std from config. Colour uses the ImageNet statistics
  (the DenseNet-121 trunks are ImageNet-pretrained and expect them); depth uses VPG's
  ``(h - 0.01) / 0.03``. Constant statistics keep a pixel's value independent of the rest of the
  scene, so Q-maps of two scenes are comparable.
- ``"per_image"``: each image's own mean and std (per colour channel), as the paper's sentence
  reads literally.

Functions take numpy arrays and return float32 numpy arrays; torch tensors are accepted too and
come back as float32 tensors on the same device (torch is imported only when one is passed).
Colour is channels-last ``(..., H, W, 3)`` unless ``channel_axis`` says otherwise; uint8 colour is
scaled to [0, 1] first, float colour is taken as already in [0, 1].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeGuard, overload

import numpy as np
from numpy.typing import ArrayLike

from pushgrasp.perception.config import NormalizationConfig

if TYPE_CHECKING:
    import torch

__all__ = ["NormalizationConfig", "normalize_color", "normalize_depth", "normalize_heightmaps"]

NORMALIZATION_MODES = ("fixed", "per_image")


def _is_torch(x: object) -> TypeGuard[torch.Tensor]:
    """A torch tensor? (Asked without importing torch, which numpy callers never need.)"""
    return type(x).__module__.split(".")[0] == "torch"


def _check_mode(cfg: NormalizationConfig) -> None:
    if cfg.mode not in NORMALIZATION_MODES:
        raise ValueError(
            f"normalize.mode={cfg.mode!r} is unknown; choose one of {NORMALIZATION_MODES}"
        )
    if cfg.mode == "fixed" and (min(cfg.color_std) <= 0 or cfg.depth_std <= 0):
        raise ValueError(
            f"normalize.color_std and depth_std must be > 0, got {list(cfg.color_std)} and "
            f"{cfg.depth_std}"
        )


@overload
def normalize_color(color: torch.Tensor, cfg: NormalizationConfig | None = None,
                    channel_axis: int = -1) -> torch.Tensor: ...
@overload
def normalize_color(color: ArrayLike, cfg: NormalizationConfig | None = None,
                    channel_axis: int = -1) -> np.ndarray: ...
def normalize_color(color: torch.Tensor | ArrayLike, cfg: NormalizationConfig | None = None,
                    channel_axis: int = -1) -> torch.Tensor | np.ndarray:
    """(color / 255 - mean) / std per channel; see the module docstring for the modes."""
    cfg = cfg or NormalizationConfig()
    _check_mode(cfg)
    if _is_torch(color):
        import torch

        x = color.float() / 255.0 if color.dtype == torch.uint8 else color.float()
        if x.shape[channel_axis] != 3:
            raise ValueError(f"colour must have 3 channels on axis {channel_axis}, got {x.shape}")
        x = x.movedim(channel_axis, -1)
        if cfg.mode == "fixed":
            mean = torch.as_tensor(cfg.color_mean, dtype=x.dtype, device=x.device)
            std = torch.as_tensor(cfg.color_std, dtype=x.dtype, device=x.device)
        else:
            dims = (-3, -2)
            mean = x.mean(dim=dims, keepdim=True)
            std = x.std(dim=dims, keepdim=True, unbiased=False).clamp_min(cfg.eps)
        return ((x - mean) / std).movedim(-1, channel_axis)
    a = np.asarray(color)
    if a.shape[channel_axis] != 3:
        raise ValueError(f"colour must have 3 channels on axis {channel_axis}, got {a.shape}")
    x = a.astype(np.float32) / np.float32(255.0) if a.dtype == np.uint8 else a.astype(np.float32)
    x = np.moveaxis(x, channel_axis, -1)
    if cfg.mode == "fixed":
        mean = np.asarray(cfg.color_mean, dtype=np.float32)
        std = np.asarray(cfg.color_std, dtype=np.float32)
    else:
        mean = x.mean(axis=(-3, -2), keepdims=True)
        std = np.maximum(x.std(axis=(-3, -2), keepdims=True), np.float32(cfg.eps))
    return np.moveaxis((x - mean) / std, -1, channel_axis).astype(np.float32, copy=False)


@overload
def normalize_depth(height: torch.Tensor, cfg: NormalizationConfig | None = None
                    ) -> torch.Tensor: ...
@overload
def normalize_depth(height: ArrayLike, cfg: NormalizationConfig | None = None) -> np.ndarray: ...
def normalize_depth(height: torch.Tensor | ArrayLike, cfg: NormalizationConfig | None = None
                    ) -> torch.Tensor | np.ndarray:
    """(height - mean) / std of a height map in metres, shape (..., H, W)."""
    cfg = cfg or NormalizationConfig()
    _check_mode(cfg)
    if _is_torch(height):
        x = height.float()
        if cfg.mode == "fixed":
            return (x - cfg.depth_mean) / cfg.depth_std
        mean = x.mean(dim=(-2, -1), keepdim=True)
        std = x.std(dim=(-2, -1), keepdim=True, unbiased=False).clamp_min(cfg.eps)
        return (x - mean) / std
    x = np.asarray(height, dtype=np.float32)
    if cfg.mode == "fixed":
        return (x - np.float32(cfg.depth_mean)) / np.float32(cfg.depth_std)
    mean = x.mean(axis=(-2, -1), keepdims=True)
    std = np.maximum(x.std(axis=(-2, -1), keepdims=True), np.float32(cfg.eps))
    return ((x - mean) / std).astype(np.float32, copy=False)


def normalize_heightmaps(hm, cfg: NormalizationConfig | None = None):
    """(normalised colour (H, W, 3), normalised height (H, W)) of a ``Heightmaps``."""
    return normalize_color(hm.color, cfg), normalize_depth(hm.height, cfg)
