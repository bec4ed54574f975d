"""Checkpoint files of a training run: written atomically, read with ``weights_only=True``.

A checkpoint is one ``torch.save`` file holding plain types and tensors only (models, target
nets, optimiser, replay buffer as tensors, RNG states, counters), so ``torch.load(path,
weights_only=True)`` reads it without unpickling code. It is first written to a temporary file in
the same directory, flushed to disk, then moved over the old one with ``os.replace``: a run
killed while saving leaves the previous checkpoint intact. A file that is truncated, corrupt or
not a pushgrasp checkpoint raises :class:`CheckpointError` naming the file and what to do.
"""

from __future__ import annotations

import os
from typing import Any

import torch

from pushgrasp.atomic import atomic_file

FORMAT = "pushgrasp.learning.checkpoint"
VERSION = 1
REQUIRED = ("format", "version", "agent", "replay", "trainer")


class CheckpointError(RuntimeError):
    """A checkpoint file could not be used."""


def save_checkpoint(path: str, payload: dict[str, Any]) -> None:
    """Write ``payload`` (plus format tags) to ``path`` atomically."""
    with atomic_file(path, "wb") as f:
        torch.save({"format": FORMAT, "version": VERSION, **payload}, f)


def load_checkpoint(path: str, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and check a checkpoint written by :func:`save_checkpoint`."""
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint {path!r} does not exist; start without resume=true or "
                              "point trainer.run_dir at the run to continue")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # truncated zip, bad pickle, foreign object, ...
        raise CheckpointError(
            f"checkpoint {path!r} is truncated or corrupt and cannot be read "
            f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); delete it "
            "to start afresh, or restore an earlier copy") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path!r} is not a pushgrasp training checkpoint")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {path!r} has format version {payload.get('version')}; "
                              f"this pushgrasp reads version {VERSION}")
    missing = [k for k in REQUIRED if k not in payload]
    if missing:
        raise CheckpointError(f"checkpoint {path!r} lacks {missing}; it is incomplete")
    return payload
