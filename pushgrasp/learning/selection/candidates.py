"""The actions selection may take from one heightmap, as the rules narrow them down.

A :class:`Candidates` holds the Q maps (``(k, H, W)`` per primitive), the heightmap, the view
margin (pixels outside the workspace, where no action goes), the allowed pixels per primitive
(``(H, W)`` or ``(k, H, W)`` bool; None: all) and a grasp check ``(rotation, row, col) -> bool``
(None: every grasp). Rules return narrowed copies; :func:`~pushgrasp.learning.selection.argmax.
greedy` takes the argmax over what is left.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import torch

GraspCheck = Callable[[int, int, int], bool]


def inside_mask(size: int, margin: int, device: torch.device) -> torch.Tensor:
    """(size, size) bool: the pixels of a heightmap inside the workspace (all but ``margin``
    pixels along each side)."""
    inside = torch.zeros(size, size, dtype=torch.bool)
    inside[margin:size - margin, margin:size - margin] = True
    return inside.to(device)


@dataclass(frozen=True)
class Candidates:
    """The allowed actions of one heightmap (see the module docstring)."""

    maps: dict[str, torch.Tensor]  # primitive -> (k, H, W) Q values
    height: np.ndarray  # (H, W) m above the table
    margin: int = 0  # view margin in pixels
    masks: dict[str, torch.Tensor] | None = None  # primitive -> (H, W) or (k, H, W) bool
    accept: GraspCheck | None = None  # grasp check; None: every grasp

    @classmethod
    def of_view(cls, maps: dict[str, torch.Tensor], height: np.ndarray,
                margin: int) -> Candidates:
        """Every action inside the workspace: with a view margin, its pixels are masked."""
        if not margin:
            return cls(maps, height)
        inside = inside_mask(int(np.asarray(height).shape[0]), margin, _device(maps))
        return cls(maps, height, margin, {"push": inside, "grasp": inside})

    @property
    def device(self) -> torch.device:
        return _device(self.maps)

    def inside(self) -> torch.Tensor:
        """(H, W) bool: the pixels inside the workspace."""
        return inside_mask(int(np.asarray(self.height).shape[0]), self.margin, self.device)

    def only(self, primitive: str) -> Candidates:
        """The same candidates for ``primitive`` alone."""
        return replace(self, maps={primitive: self.maps[primitive]})


def _device(maps: dict[str, torch.Tensor]) -> torch.device:
    return next(iter(maps.values())).device
