"""A UR controller on loopback: RTDE, URScript and dashboard servers, the URScript interpreter,
and the plants they drive (the kinematic arm + ``FakeRG2`` for unit tests; the MuJoCo cell is
``hal.twin``'s). Never imports ``hal.sim``: the twin composes the two.
"""

from pushgrasp.hal.fake.controller import (
    CONTROLLER_VERSION,
    DEFAULT_Q0,
    STANDARD_PORTS,
    FakeURController,
)
from pushgrasp.hal.fake.plant import FakeRG2, KinematicPlant, Plant
from pushgrasp.hal.fake.script import ScriptError, parse_program

__all__ = ["CONTROLLER_VERSION", "DEFAULT_Q0", "STANDARD_PORTS", "FakeRG2", "FakeURController",
           "KinematicPlant", "Plant", "ScriptError", "parse_program"]
