"""The flattened action of ``pushgrasp/PushGrasp-v0``: one ``Discrete`` index per action.

The index enumerates ``(primitive, rotation, row, col)`` in C order, the order of the agent's
stacked Q maps ``(2, R, H, W)``: ``index = ((p * R + r) * H + row) * W + col``
(``numpy.ravel_multi_index``), so the argmax of the flattened maps is the action itself.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class FlatAction(gym.ActionWrapper):
    """``Discrete(2 R H W)`` over an environment with a ``MultiDiscrete([2, R, H, W])`` action."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, spaces.MultiDiscrete):
            raise ValueError(f"FlatAction wraps a MultiDiscrete action space, got "
                             f"{env.action_space}")
        self.nvec = tuple(int(n) for n in env.action_space.nvec)
        self.action_space = spaces.Discrete(int(np.prod(self.nvec)))

    def action(self, action: Any) -> np.ndarray:
        """The ``MultiDiscrete`` action of flat index ``action``."""
        a = np.asarray(action)
        n = int(np.prod(self.nvec))  # the size of the flat Discrete space
        if a.shape != () or a.dtype.kind not in "iu" or not 0 <= int(a) < n:
            raise ValueError(f"a flat action is a whole number in 0..{n - 1}, got {action!r}")
        return np.array(np.unravel_index(int(a), self.nvec), dtype=np.int64)

    def flat(self, action: Any) -> int:
        """The flat index of a ``MultiDiscrete`` action (the inverse of :meth:`action`)."""
        return int(np.ravel_multi_index(tuple(int(v) for v in action), self.nvec))
