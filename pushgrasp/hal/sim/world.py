"""The simulated cell at run time: ``SimWorld`` is the physics of ``physics.SimPhysics`` with the
UR5, RG2 and D435 of ``devices`` and the scene manager of ``scene`` on it.

Frames: the MuJoCo world frame *is* the UR controller's ``base`` frame, so every pose the
simulator reports is already in the robot frame (see ``model``). Arm control: see ``devices``
(computed torque, chosen by measured tracking error).
"""

from __future__ import annotations

from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.sim.devices import SimArm, SimCamera, SimGripper
from pushgrasp.hal.sim.model import SpecHook
from pushgrasp.hal.sim.physics import SimPhysics
from pushgrasp.hal.sim.scene import Scene


class SimWorld(SimPhysics):
    """The simulated cell: ``.arm``, ``.gripper``, ``.camera``, ``.scene``, ``.workspace``,
    ``.model``, ``.data`` (the physics and its public methods: ``SimPhysics``).

    ``seed`` decides every random choice (object drops, depth noise): the same config and seed give
    the same scenes bit for bit. ``spec_hook(spec)`` may add bodies before the first compile.
    The model is recompiled when the scene's objects change (``scene.reset``/``scene.place``), so
    hold on to the world, not to ``world.model``/``world.data``.
    """

    def __init__(self, cfg: SimConfig | None = None, seed: int = 0,
                 spec_hook: SpecHook | None = None) -> None:
        super().__init__(cfg, seed, spec_hook)
        self.arm = SimArm(self)
        self.gripper = SimGripper(self)
        self.camera = SimCamera(self, self.noise_rng)
        self.scene = Scene(self)

    def check_fault(self) -> str | None:
        """A description of a simulation fault of the robot or the scene's objects, or None
        (``Scene.check_fault``)."""
        return self.scene.check_fault()
