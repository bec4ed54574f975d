"""Configuration of perception: heightmaps, input normalisation, change detection, calibration.

``PerceptionConfig`` is the group the training and evaluation apps compose (its fields mirror a
``perception:`` section of their yaml); ``CalibrateConfig`` mirrors ``conf/calibrate.yaml``.
The default values that were chosen by measurement say where the measurement lives.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class HeightmapConfig:
    # How cells that no point reached are filled: "zero" (VPG), "nearest", "border" (see
    # ``perception.heightmap``). Chosen by measurement against the simulator's true heights:
    # see ``perception.bench.measure_fill_errors``.
    fill: str = "border"
    small_hole: int = 4  # cells; "border" fills holes up to this size with their border's median


@dataclass
class NormalizationConfig:
    # "fixed": constants below (VPG); "per_image": each image's own mean / std (paper's wording).
    mode: str = "fixed"
    color_mean: list[float] = field(default_factory=lambda: [0.485, 0.456, 0.406])  # ImageNet
    color_std: list[float] = field(default_factory=lambda: [0.229, 0.224, 0.225])  # ImageNet
    depth_mean: float = 0.01  # m (VPG)
    depth_std: float = 0.03  # m (VPG)
    eps: float = 1.0e-6  # floor of a per-image std (a blank image)


@dataclass
class ChangeConfig:
    # "pdd" (eq. 45), "pixel_count" (VPG) or "either". Thresholds measured on scripted simulated
    # pushes with depth noise on: see the docstring of ``perception.change``.
    method: str = "pdd"
    pdd_threshold: float = 8.0  # tau of eq. 45, metre-pixels (sum of |dh| in metres)
    pdd_deadband: float = 0.005  # m; per-pixel |dh| at or below this is noise, not summed
    dh_min: float = 0.01  # m (VPG)
    dh_max: float = 0.3  # m (VPG)
    pixel_count_threshold: int = 300  # pixels (VPG)


@dataclass
class PerceptionConfig:
    heightmap: HeightmapConfig = field(default_factory=HeightmapConfig)
    normalize: NormalizationConfig = field(default_factory=NormalizationConfig)
    change: ChangeConfig = field(default_factory=ChangeConfig)
