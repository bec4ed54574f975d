"""The MuJoCo cell: ``SimWorld(cfg, seed)`` with ``.arm``, ``.gripper``, ``.camera``, ``.scene``."""

from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.sim.world import SimWorld

__all__ = ["SimConfig", "SimWorld"]
