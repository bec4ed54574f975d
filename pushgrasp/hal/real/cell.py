"""``RealCell``: the real devices of one cell, built from a :class:`RealConfig`.

The counterpart of ``hal.sim.SimWorld`` for ``robot=real``: ``.arm`` (:class:`UR5Arm`),
``.gripper`` (:class:`RG2Gripper`, sharing the arm's controller connection and safety latch),
``.camera`` (:class:`RealSenseCamera`), ``.workspace`` and ``.scene = None`` (nobody resets a real
table but a person). Nothing is opened until ``connect()`` (or ``with cell:``).
"""

from __future__ import annotations

from pushgrasp.hal.real.arm import UR5Arm
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.real.gripper import RG2Gripper
from pushgrasp.workspace import Workspace


class RealCell:
    """UR5 + RG2 + D435 of one real cell."""

    scene = None

    def __init__(self, cfg: RealConfig | None = None) -> None:
        self.cfg = cfg or RealConfig()
        self.arm = UR5Arm(self.cfg)
        self.gripper = RG2Gripper(self.cfg, connection=self.arm.connection)
        self.camera = RealSenseCamera(self.cfg.camera)
        w = self.cfg.workspace
        self.workspace = Workspace(w.x_min, w.x_max, w.y_min, w.y_max, w.z_table, w.z_max,
                                   w.resolution)

    def connect(self) -> None:
        self.arm.connect()
        self.gripper.connect()
        self.camera.connect()

    def disconnect(self) -> None:
        self.camera.disconnect()
        self.gripper.disconnect()
        self.arm.disconnect()

    def __enter__(self) -> RealCell:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()
