"""Eq. 40: the greedy action, the argmax over the push and the grasp Q maps together.

Eqs 38-39 give one ``(k, H, W)`` Q map per primitive (k = ``model.num_rotations``); the action
is the primitive, rotation and pixel of the largest value over the pixels allowed per primitive.
With a grasp check (``primitives.grasp_landing``) the grasp is the best of the
``LANDING_CANDIDATES`` highest-Q grasps it accepts, or the best grasp if it accepts none.
"""

from __future__ import annotations

import numpy as np
import torch

from pushgrasp.learning.selection.candidates import Candidates, GraspCheck
from pushgrasp.workcell import Action

LANDING_CANDIDATES = 300  # highest-Q grasps a grasp check may look through, best first


def greedy(maps: dict[str, torch.Tensor], masks: dict[str, torch.Tensor] | None = None,
           accept: GraspCheck | None = None) -> Action:
    """Eq. 40 over ``maps`` (``masks``: the pixels allowed per primitive, (H, W) broadcast over
    rotations or (k, H, W); ``accept``: the grasp check)."""
    best: Action | None = None
    for p, m in maps.items():
        if masks is not None:
            m = m.masked_fill(~masks[p], float("-inf"))
        cand = accepted_grasp(m, accept) if p == "grasp" and accept else None
        if cand is None:
            cand = argmax_action(p, m)
        if best is None or cand.q_value > best.q_value:
            best = cand
    assert best is not None
    return best


def best_of(c: Candidates) -> Action:
    """Eq. 40 over the actions ``c`` allows."""
    return greedy(c.maps, c.masks, c.accept)


def argmax_action(primitive: str, m: torch.Tensor) -> Action:
    """The action at the largest value of the (k, H, W) map ``m``."""
    flat = int(torch.argmax(m))
    return Action(primitive, *unravel(flat, m), float(m.reshape(-1)[flat]),
                  num_rotations=int(m.shape[0]))


def unravel(flat: int, m: torch.Tensor) -> tuple[int, int, int]:
    """(rotation, row, col) of flat index ``flat`` into a (k, H, W) map."""
    r, rem = divmod(flat, m.shape[1] * m.shape[2])
    row, col = divmod(rem, m.shape[2])
    return r, row, col


def accepted_grasp(m: torch.Tensor, accept: GraspCheck) -> Action | None:
    """The best of the ``LANDING_CANDIDATES`` highest grasps of ``m`` that ``accept`` takes;
    None if it takes none of them (or none is allowed)."""
    q, idx = torch.topk(m.reshape(-1), min(LANDING_CANDIDATES, m.numel()))
    for qq, flat in zip(q.tolist(), idx.tolist(), strict=True):
        if not np.isfinite(qq):
            break
        r, row, col = unravel(flat, m)
        if accept(r, row, col):
            return Action("grasp", r, row, col, qq, num_rotations=int(m.shape[0]))
    return None
