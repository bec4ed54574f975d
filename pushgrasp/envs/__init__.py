"""Gymnasium environments of the workcell (the optional ``gym`` extra:
``pip install 'pushgrasp[gym]'``).

Importing this package registers ``pushgrasp/PushGrasp-v0`` (:class:`PushGraspEnv`)::

    import gymnasium as gym
    import pushgrasp.envs  # noqa: F401  (registers the environment)

    env = gym.make("pushgrasp/PushGrasp-v0", scenario="challenging/00")
    flat = FlatAction(env)  # the same actions as one Discrete index

The environments sit beside ``apps`` and build the cell with the apps' own builders
(``apps.build``), so a Gymnasium agent acts on exactly the cell ``pushgrasp-eval`` evaluates.
"""

from __future__ import annotations

INSTALL_HINT = "pip install 'pushgrasp[gym]'"

try:
    import gymnasium
except ImportError:
    raise ImportError(f"pushgrasp.envs needs Gymnasium (>= 1.0), which is not installed: "
                      f"{INSTALL_HINT}") from None

from pushgrasp.envs.workcell_env import PushGraspEnv  # noqa: E402
from pushgrasp.envs.wrappers import FlatAction  # noqa: E402

ENV_ID = "pushgrasp/PushGrasp-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="pushgrasp.envs.workcell_env:PushGraspEnv")

__all__ = ["ENV_ID", "FlatAction", "PushGraspEnv"]
