"""``agent.action_mask: objects``: act only near an object, as SPOT (the paper's ref. [11]) masks
its actions (an option; the paper lets every pixel compete).

A pixel is allowed when an object pixel (height above ``mask_height``) lies within
``grasp_mask_pixels`` (grasp) or ``push_mask_pixels`` (push) of it, in the Chebyshev metric.
An empty table allows every pixel (nothing to avoid). The mask bounds selection, exploration
and the labels' argmax. It removes grasps aimed at bare table (measured in
docs/experiments/selection_rules.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
import torch.nn.functional as F

from pushgrasp.learning.selection.candidates import Candidates
from pushgrasp.learning.selection.rule import Stateless


def dilate(occ: torch.Tensor, r: int) -> torch.Tensor:
    """(1, 1, H, W) max over the (2r + 1)-pixel square around each pixel (Chebyshev distance r),
    as a row pass then a column pass: the same values as one square window, in 2(2r + 1)
    comparisons a pixel instead of (2r + 1)^2."""
    k = 2 * r + 1
    rows = F.max_pool2d(occ, (1, k), stride=1, padding=(0, r))
    return F.max_pool2d(rows, (k, 1), stride=1, padding=(r, 0))


class ObjectMask(Stateless):
    """Pixels within ``grasp_pixels`` / ``push_pixels`` of an object pixel (see module doc)."""

    selection_only = False

    def __init__(self, mask_height: float, grasp_pixels: int, push_pixels: int) -> None:
        self.mask_height = float(mask_height)
        self.pixels = {"push": int(push_pixels), "grasp": int(grasp_pixels)}

    def restrict(self, c: Candidates) -> Candidates:
        occ = torch.from_numpy(np.asarray(c.height) > self.mask_height).float()[None, None]
        if not bool(occ.any()):
            return c
        out = {}
        for p in ("push", "grasp"):
            m = (dilate(occ, self.pixels[p])[0, 0] > 0).to(c.device)
            out[p] = m if c.masks is None else m & c.masks[p]
        return replace(c, masks=out)
