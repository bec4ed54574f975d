"""The twin's own side channel to its table: the simulation's scene, reached between ticks.

On the real cell a person clears or arranges the table; on the twin :class:`TwinScene` does it,
never through the robot's protocols. It offers the workcell exactly what a simulated scene offers
(``reset``, ``place``, ``recover``, object counts, lift watches), each call made under the
controller's lock so the physics thread never steps a half-built model; so is every attribute read
(``objects``, ``settled``, ``world``: whoever then reads that world's state holds the lock too,
``TwinCell.lock``). A rebuild (``reset``,
``place``, ``recover``) puts the arm at the simulation's ``home_q`` with the fingers open, as a
person leaves the cell (tool output 0, which drives the RG2, at its open level); the controller then
holds the arm there (no program runs across it).

``recover`` (after a faulted action) first brings the robot back through its adapters, as an
operator would: ``recover_robot`` (the twin's reconnect, power-on and dashboard unlock), then
rebuilds the table. ``reset`` and ``place`` do the same check first (a controller restarted
between two runs is brought back before the next run starts).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from pushgrasp.hal.fake.controller import FakeURController
from pushgrasp.hal.fake.interpreter import TOOL_OUTPUT_BIT
from pushgrasp.hal.twin.plant import MujocoPlant

REBUILDS = ("reset", "place")


class TwinScene:
    """A ``hal.sim`` scene behind the twin controller's lock (see module docstring)."""

    def __init__(self, scene: Any, controller: FakeURController, plant: MujocoPlant,
                 recover_robot: Callable[[], None] | None = None) -> None:
        self._scene = scene
        self._controller = controller
        self._plant = plant
        self._recover_robot = recover_robot

    @property
    def controller(self) -> FakeURController:
        """The twin's controller, whose lock guards the scene (for fault injection)."""
        return self._controller

    def __getattr__(self, name: str) -> Any:
        with self._controller.lock:  # a property may read the world; a rebuild changes all
            value = getattr(self._scene, name)
        if not callable(value):
            return value

        @functools.wraps(value)
        def locked(*args: Any, **kwargs: Any) -> Any:
            if name in REBUILDS and self._recover_robot is not None:
                self._recover_robot()  # whoever resets the table looks at the robot too
            with self._controller.lock:
                out = value(*args, **kwargs)
                if name in REBUILDS:
                    self._rebuilt()
                return out

        return locked

    def recover(self) -> str | None:
        """Bring the robot back (``recover_robot``), then rebuild the table as it was last made;
        returns the simulator fault recovered from, if any."""
        if self._recover_robot is not None:
            self._recover_robot()
        with self._controller.lock:
            fault = self._scene.recover()
            self._rebuilt()
        return fault

    def _rebuilt(self) -> None:
        self._plant.adopt()
        self._plant.rg2.reopen_after_rebuild()
        # the RG2 follows tool output 0's level: open fingers need the open level, else the next
        # close writes the level the output already has and the fingers never move
        self._controller.digital_out &= ~(1 << TOOL_OUTPUT_BIT)
        self._controller.plant_changed()
