"""The fake UR5 controller, kept importable (and runnable) here for existing users.

It lives in :mod:`pushgrasp.hal.fake`; ``python -m pushgrasp.hal.real.fake_controller
[--standard-ports]`` still starts it.
"""

from pushgrasp.hal.fake.controller import (
    CONTROLLER_VERSION,
    DEFAULT_Q0,
    STANDARD_PORTS,
    FakeURController,
    main,
)
from pushgrasp.hal.fake.plant import FakeRG2, KinematicPlant
from pushgrasp.hal.fake.script import ScriptError, parse_program

__all__ = ["CONTROLLER_VERSION", "DEFAULT_Q0", "STANDARD_PORTS", "FakeRG2", "FakeURController",
           "KinematicPlant", "ScriptError", "main", "parse_program"]

if __name__ == "__main__":
    main()
