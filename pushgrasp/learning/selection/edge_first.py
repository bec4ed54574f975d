"""``agent.edge_first_pixels``: clear objects at the workspace's border first (an option,
selection only; the labels keep eq. 34's greedy action; docs/experiments/selection_rules.md
section 21).

The best grasp centred on an object (a pixel above ``mask_height``) within ``pixels`` of the
workspace's border (the heightmap's, inside any view margin), among those the other rules allow,
replaces the greedy action when its Q is at most ``bonus`` below it. Objects at the edge are
then cleared before a grasp next to them can knock them over it. Where a grasp it chose failed,
the rule skips grasps within ``EDGE_FIRST_SKIP_PIXELS`` of that spot until a grasp succeeds (the
greedy choice may still go there), so objects it cannot hold do not become a streak of failures.
"""

from __future__ import annotations

import numpy as np
import torch

from pushgrasp.learning.selection.argmax import accepted_grasp, argmax_action
from pushgrasp.learning.selection.candidates import Candidates
from pushgrasp.workcell import Action

EDGE_FIRST_SKIP_PIXELS = 20  # 4 cm (a block's longest side) around a failed edge-first grasp


class EdgeFirst:
    """Overrides the greedy action with a grasp at the border (see the module docstring)."""

    selection_only = True

    def __init__(self, pixels: int, bonus: float, mask_height: float) -> None:
        self.pixels, self.bonus, self.mask_height = int(pixels), float(bonus), float(mask_height)
        self.chosen: Action | None = None  # the grasp chosen over the greedy one last
        self.skip: list[tuple[int, int]] = []  # (row, col) of its failed grasps since a success

    def restrict(self, c: Candidates) -> Candidates:
        return c

    def override(self, best: Action, c: Candidates) -> Action:
        self.chosen = None
        if "grasp" not in c.maps:
            return best
        grasp_q = c.maps["grasp"]
        h, w = grasp_q.shape[-2:]
        k = self.pixels + c.margin  # from the workspace's border
        band = torch.from_numpy(np.asarray(c.height) > self.mask_height).to(grasp_q.device)
        band[k:h - k, k:w - k] = False
        if c.margin:
            band &= c.inside()
        s = EDGE_FIRST_SKIP_PIXELS
        for r, col in self.skip:  # an edge-first grasp failed there: not again yet
            band[max(r - s, 0):r + s + 1, max(col - s, 0):col + s + 1] = False
        if c.masks is not None:  # (H, W), or (k, H, W) from the no-repeat rule
            band = band & c.masks["grasp"]
        if not bool(band.any()):
            return best
        m = grasp_q.masked_fill(~band, float("-inf"))
        cand = accepted_grasp(m, c.accept) if c.accept else None
        if cand is None and c.accept is None:
            cand = argmax_action("grasp", m)
        if cand is None or cand.q_value + self.bonus < best.q_value:
            return best
        self.chosen = cand
        return cand

    def observe(self, action: Action, grasp_success: bool, changed: bool | None) -> None:
        chosen, self.chosen = self.chosen, None
        if action.primitive != "grasp":
            return
        if grasp_success:
            self.skip = []
        elif chosen is not None and action == chosen:
            self.skip.append((action.row, action.col))

    def reset(self) -> None:
        self.chosen, self.skip = None, []
