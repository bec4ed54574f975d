"""``primitives.grasp_landing``: grasp only where the gripper's fingers can land.

The check itself belongs to the workcell (``Workcell.landing_check``, or its picklable
``GraspLanding`` in the Ape-X learner): ``source(height, num_rotations)`` is a grasp check
``(rotation, row, col) -> bool`` on that heightmap, or None (``grasp_landing: any``). The
greedy grasp is then the best of the highest-Q grasps it accepts
(:mod:`~pushgrasp.learning.selection.argmax`); the check bounds selection, exploration and the
labels' argmax alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from pushgrasp.learning.selection.candidates import Candidates, GraspCheck
from pushgrasp.learning.selection.rule import Stateless

LandingSource = Callable[[np.ndarray, int], GraspCheck | None]


class LandingCheck(Stateless):
    """The workcell's landing check as the grasp check of the candidates."""

    selection_only = False

    def __init__(self, source: LandingSource, num_rotations: int) -> None:
        self.source, self.num_rotations = source, int(num_rotations)

    def restrict(self, c: Candidates) -> Candidates:
        return replace(c, accept=self.source(c.height, self.num_rotations))
