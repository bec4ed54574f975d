"""``agent.no_change_skip_pixels``: do not repeat an action that failed and changed nothing
(an option, selection only; the labels keep eq. 34's argmax).

After an action that failed and after which no change was detected (a grasp that held nothing,
a push or a refused action that moved nothing), the greedy choice skips the same primitive
within ``pixels`` of its pixel (Chebyshev) and ``NO_CHANGE_SKIP_ROTATIONS`` rotation step of it
(a grasp: also the same jaw line 180 degrees apart), until a change is detected or the scene is
reset. The scene is as it was, so the same action would fail again (how seldom such a repeat
succeeds is measured in docs/experiments/selection_rules.md section 25). Where it would leave no
action at all, the other rules' candidates apply unchanged.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from pushgrasp.learning.selection.candidates import Candidates
from pushgrasp.workcell import Action

NO_CHANGE_SKIP_ROTATIONS = 1  # rotation steps either side of a failed action that are skipped


class NoRepeat:
    """Skips the actions near one that failed and changed nothing (see the module docstring)."""

    selection_only = True

    def __init__(self, pixels: int, num_rotations: int) -> None:
        self.pixels, self.num_rotations = int(pixels), int(num_rotations)
        # (primitive, rotation, row, col) of each action that failed and changed nothing since
        # the last change
        self.failed: list[tuple[str, int, int, int]] = []

    def skipped_rotations(self, primitive: str, rotation: int) -> list[int]:
        """The rotations skipped around a failed ``rotation``: one step either side, and for a
        grasp the same steps 180 degrees apart (the same jaw line)."""
        k, d = self.num_rotations, NO_CHANGE_SKIP_ROTATIONS
        centres = [rotation, rotation + k // 2] if primitive == "grasp" else [rotation]
        return sorted({(c + j) % k for c in centres for j in range(-d, d + 1)})

    def restrict(self, c: Candidates) -> Candidates:
        if not self.failed:
            return c
        s, out = self.pixels, {}
        for p, m in c.maps.items():
            base = (torch.ones(m.shape[-2:], dtype=torch.bool, device=m.device)
                    if c.masks is None else c.masks[p])
            allow = base.expand(m.shape).clone()
            for prim, rot, row, col in self.failed:
                if prim != p:
                    continue
                for r in self.skipped_rotations(prim, rot):
                    allow[r, max(row - s, 0):row + s + 1, max(col - s, 0):col + s + 1] = False
            out[p] = allow
        if not any(bool(v.any()) for v in out.values()):
            return c
        return replace(c, masks=out)

    def override(self, best: Action, c: Candidates) -> Action:
        return best

    def observe(self, action: Action, grasp_success: bool, changed: bool | None) -> None:
        if changed is None:  # not known: the memory stays as it is
            return
        if changed or grasp_success:
            self.failed = []
        else:
            self.failed.append((action.primitive, int(action.rotation), int(action.row),
                                int(action.col)))

    def reset(self) -> None:
        self.failed = []
