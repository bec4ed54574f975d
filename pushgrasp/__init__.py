"""pushgrasp: deep Q-learning of pushing and grasping synergies for a UR5 + RG2 + D435.

Data flow: ``apps -> learning -> workcell -> control, perception -> hal, kinematics``.

MuJoCo renders headless through EGL: ``MUJOCO_GL=egl`` is set here, before any submodule can
import mujoco, unless the user already chose a backend.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
