"""Did a push change the scene? The test behind the push reward (paper eqs 43-45).

Two rules, chosen by ``ChangeConfig.method``:

- ``"pdd"`` (paper, eqs 44-45): PDD = sum over pixels of |s_t - s_(t-1)| on the height maps,
  change if PDD > tau. Units: metre-pixels (the sum of per-pixel height differences in metres; at
  0.002 m/pixel, multiply by 4e-6 m^2 for the swept volume). Pixels whose |dh| is at most
  ``pdd_deadband`` are left out of the sum: without it, depth noise alone, summed over every
  pixel, scores about as much as a moved block.
- ``"pixel_count"`` (VPG): change if more than ``pixel_count_threshold`` pixels have
  ``dh_min < |dh| < dh_max``.
- ``"either"``: change if either rule fires.

Defaults (``ChangeConfig``): ``method="pdd"``, tau = 6 metre-pixels with a 1 cm dead band (VPG's
``dh_min``); VPG's count rule keeps its 300 pixels. They were chosen by the simulation experiment
``pushgrasp.bench.perception.measure_change_detection`` (results in docs/MEASUREMENTS.md; speed
in docs/PERFORMANCE_NOTES.md).
"""

from __future__ import annotations

from typing import Protocol, TypeAlias, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from pushgrasp.perception.config import ChangeConfig

__all__ = ["ChangeConfig", "pdd", "changed_pixels", "change_detected", "CHANGE_METHODS"]

CHANGE_METHODS = ("pdd", "pixel_count", "either")


@runtime_checkable
class HasHeight(Protocol):
    """Anything that carries an (H, W) height map in metres, as ``Heightmaps`` does."""

    height: np.ndarray


HeightInput: TypeAlias = HasHeight | ArrayLike  # a Heightmaps, or an (H, W) array of metres


def _height(x: HeightInput) -> np.ndarray:
    h = x.height if isinstance(x, HasHeight) else x
    return np.asarray(h, dtype=np.float32)


def _pair(prev: HeightInput, cur: HeightInput) -> np.ndarray:
    a, b = _height(prev), _height(cur)
    if a.shape != b.shape:
        raise ValueError(f"height maps differ in shape: previous {a.shape}, current {b.shape}")
    return np.abs(b - a)


def pdd(prev: HeightInput, cur: HeightInput, deadband: float = 0.0) -> float:
    """PDD = sum |s_t - s_(t-1)| (eq. 44) over pixels with |dh| > ``deadband`` (metres).

    ``prev``, ``cur``: ``Heightmaps`` or (H, W) height arrays in metres.
    """
    dh = _pair(prev, cur)
    if deadband > 0:
        return float(dh[dh > deadband].sum(dtype=np.float64))
    return float(dh.sum(dtype=np.float64))


def changed_pixels(prev: HeightInput, cur: HeightInput, dh_min: float = 0.01,
                   dh_max: float = 0.3) -> int:
    """Number of pixels with ``dh_min < |dh| < dh_max`` (VPG's rule)."""
    dh = _pair(prev, cur)
    return int(np.count_nonzero((dh > dh_min) & (dh < dh_max)))


def change_detected(prev: HeightInput, cur: HeightInput, cfg: ChangeConfig | None = None
                    ) -> bool:
    """True if the scene changed between two height maps (eq. 45 or VPG's rule, per ``cfg``)."""
    cfg = cfg or ChangeConfig()
    if cfg.method not in CHANGE_METHODS:
        raise ValueError(f"change.method={cfg.method!r} is unknown; choose one of {CHANGE_METHODS}")
    dh = _pair(prev, cur)
    by_pdd = by_count = False
    if cfg.method in ("pdd", "either"):
        kept = dh[dh > cfg.pdd_deadband] if cfg.pdd_deadband > 0 else dh
        by_pdd = float(kept.sum(dtype=np.float64)) > cfg.pdd_threshold
    if cfg.method in ("pixel_count", "either"):
        n = np.count_nonzero((dh > cfg.dh_min) & (dh < cfg.dh_max))
        by_count = int(n) > cfg.pixel_count_threshold
    return by_pdd or by_count
