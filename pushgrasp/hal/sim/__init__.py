"""The MuJoCo cell: ``SimWorld(cfg, seed)`` with ``.arm``, ``.gripper``, ``.camera``, ``.scene``.

Modules: ``model`` (the MjSpec of the cell), ``physics`` (its model and data stepped with the
controllers in the loop), ``devices``, ``scene`` (the objects on the table), ``world`` (all of
them together); the object library: ``shapes``, ``rotations``, ``objects`` (``ObjectSpec``),
``mjcf`` (an object's geoms), ``samplers`` (random, border and packed scenes, a test case) and
``testcases`` (VPG's files).

Rendering is headless: without a display (no ``DISPLAY``/``WAYLAND_DISPLAY``) and with no
``MUJOCO_GL`` chosen, ``MUJOCO_GL=egl`` is set before MuJoCo is imported.
"""

import os

if not os.environ.get("MUJOCO_GL") and not (os.environ.get("DISPLAY")
                                             or os.environ.get("WAYLAND_DISPLAY")):
    os.environ["MUJOCO_GL"] = "egl"

from pushgrasp.hal.sim.config import SimConfig  # noqa: E402
from pushgrasp.hal.sim.world import SimWorld  # noqa: E402

__all__ = ["SimConfig", "SimWorld"]
