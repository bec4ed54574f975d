"""What a fake UR controller moves: the ``Plant`` protocol and the kinematic unit-test plant.

The controller (:mod:`~pushgrasp.hal.fake.controller`) interprets URScript into a commanded joint
trajectory, one sample per controller tick, and hands each sample to its plant; the plant says
where the arm really is, what force the tool feels and how wide the RG2 is. Two plants exist:

* :class:`KinematicPlant` (here): the arm is exactly where it was commanded; a horizontal surface
  under the tool (``contact_surface_z``) pushes back as a spring; :class:`FakeRG2` fingers move
  at a constant speed and stop at ``object_width``. For the real adapters' unit tests.
* ``hal.twin.plant.MujocoPlant``: the MuJoCo workcell, tracking the commanded samples with
  computed torque (the digital twin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from pushgrasp.hal.real.config import GripperConfig
from pushgrasp.kinematics import dh


@runtime_checkable
class PlantGripper(Protocol):
    """The RG2 as a plant: a commanded width, a measured width and its tool-analog voltage."""

    max_width: float
    target: float

    def command(self, width: float, force: float | None = None) -> None:
        """Move the fingers toward ``width`` metres (clipped to the stroke), pressing with
        ``force`` newtons where given (``rg_grip``), else the preset force."""
        ...

    @property
    def width(self) -> float:
        """The opening between the fingers now, metres."""
        ...

    @property
    def moving(self) -> bool:
        """True while the fingers still travel toward their goal."""
        ...

    @property
    def volts(self) -> float:
        """The width as the voltage the RG2 puts on the tool analog input."""
        ...


@runtime_checkable
class Plant(Protocol):
    """The arm and gripper a fake controller drives (see module docstring)."""

    @property
    def rg2(self) -> PlantGripper:
        """The plant's gripper."""
        ...

    @property
    def q(self) -> np.ndarray:
        """Measured joint positions (6,), rad (``actual_q``)."""
        ...

    @property
    def qd(self) -> np.ndarray:
        """Measured joint velocities (6,), rad/s (``actual_qd``)."""
        ...

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` (controller start-up)."""
        ...

    def step(self, dt: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        """Advance ``dt`` seconds of controller time following the commanded sample."""
        ...

    def tcp_pose(self) -> np.ndarray:
        """Measured pose of ``tool0`` in base (4x4)."""
        ...

    def tcp_force(self) -> np.ndarray:
        """Contact force on the tool (3,), newtons in base, before any sensor offset."""
        ...


@dataclass
class FakeRG2:
    """An RG2 whose fingers move at ``speed`` toward the commanded width; closing stops at
    ``object_width`` when one is set (an object between the fingers)."""

    width: float = 0.110
    target: float = 0.110
    max_width: float = 0.110
    speed: float = 0.16  # m/s
    object_width: float | None = None
    volts_closed: float = GripperConfig.volts_closed
    volts_open: float = GripperConfig.volts_open
    commands: list[tuple[str, float]] = field(default_factory=list)

    def command(self, width: float, force: float | None = None) -> None:
        self.target = float(np.clip(width, 0.0, self.max_width))
        self.commands.append(("width", self.target))

    @property
    def moving(self) -> bool:
        return abs(self._goal() - self.width) > 1e-9

    def _goal(self) -> float:
        goal = self.target
        if self.object_width is not None and goal < self.object_width <= self.width + 1e-12:
            goal = self.object_width
        return goal

    def step(self, dt: float) -> None:
        goal = self._goal()
        step = self.speed * dt
        self.width += float(np.clip(goal - self.width, -step, step))

    @property
    def volts(self) -> float:
        return volts_for_width(self.width, self.max_width, self.volts_closed, self.volts_open)


def volts_for_width(width: float, max_width: float,
                    volts_closed: float = GripperConfig.volts_closed,
                    volts_open: float = GripperConfig.volts_open) -> float:
    """The RG2's width signal: linear from ``volts_closed`` (0 m) to ``volts_open``
    (``max_width``), the mapping :class:`~pushgrasp.hal.real.config.GripperConfig` reads."""
    return volts_closed + (volts_open - volts_closed) * float(width) / float(max_width)


class KinematicPlant:
    """The unit-test plant: the arm is where it was commanded (``actual_q`` = the commanded
    sample, ``actual_qd`` its finite difference), over an empty world.

    ``contact_surface_z``: base z (m) of a horizontal surface under the tool flange, None for free
    space; the force is ``contact_stiffness`` (N/m) times how far tool0 lies below it, pointing
    up. The surface does not stop the arm."""

    def __init__(self, q0: np.ndarray, rg2: FakeRG2 | None = None) -> None:
        self.rg2 = rg2 or FakeRG2()
        self._q = np.array(q0, dtype=np.float64)
        self._qd = np.zeros(6)
        self.contact_surface_z: float | None = None
        self.contact_stiffness = 20_000.0

    @property
    def q(self) -> np.ndarray:
        return self._q

    @property
    def qd(self) -> np.ndarray:
        return self._qd

    def reset(self, q: np.ndarray) -> None:
        self._q = np.array(q, dtype=np.float64)
        self._qd = np.zeros(6)

    def step(self, dt: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        self._q = np.array(q, dtype=np.float64)
        self._qd = np.array(qd, dtype=np.float64)
        self.rg2.step(dt)

    def tcp_pose(self) -> np.ndarray:
        return dh.fk(self._q)

    def tcp_force(self) -> np.ndarray:
        f = np.zeros(3)
        if self.contact_surface_z is not None:
            depth = self.contact_surface_z - float(dh.fk(self._q)[2, 3])
            f[2] = self.contact_stiffness * max(depth, 0.0)
        return f
