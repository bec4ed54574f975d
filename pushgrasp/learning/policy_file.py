"""Trained policies as small weights-only files, and the policy shipped with the package.

A policy file is one ``torch.save`` dict of plain types and tensors (``torch.load(path,
weights_only=True)`` reads it without unpickling code): the online Q-networks' state dict in
fp32, the exact model, agent and ablation configs they were trained with, the precision and layout
they were trained in (kept where the model says ``auto``), the heightmap size and the number of
training iterations. Beside it, ``<name>.json`` holds the file's SHA-256, the same
configs and how the policy was made (command, seed, CPU, wall time, measured success), so a user
can check the file and regenerate it. A training checkpoint (``checkpoint.pt``, with its replay
buffer) becomes a policy file by :func:`export_policy` (sizes: docs/PERFORMANCE_NOTES.md);
``pushgrasp-export`` is its command line.

The shipped policy is ``pushgrasp/models/compact_seed0.pt`` (``models/`` at the top of the
repository links there); ``pushgrasp-eval`` uses it when no ``checkpoint`` is given, and takes
any policy shipped beside it by name (``checkpoint=compact_seed0_border``), as
``trainer.init_weights`` does (:func:`shipped_or_path`).
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib import resources
from typing import Any

import torch

from pushgrasp.atomic import atomic_file
from pushgrasp.learning.checkpoint import CheckpointError, load_checkpoint

FORMAT = "pushgrasp.learning.policy"
VERSION = 1
SHIPPED_NAME = "compact_seed0.pt"


class PolicyFileError(CheckpointError):
    """A policy file is missing, damaged or does not match its checksum."""


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sidecar(path: str) -> str:
    """``<name>.json`` beside the policy file ``<name>.pt``."""
    return os.path.splitext(path)[0] + ".json"


def shipped_policy_path() -> str:
    """Path of the policy shipped inside the package (it may not exist in a source checkout
    that has not been given one)."""
    return str(resources.files("pushgrasp.models").joinpath(SHIPPED_NAME))


def shipped_policies() -> dict[str, str]:
    """Every policy file shipped inside the package: ``{name without .pt: path}``."""
    root = resources.files("pushgrasp.models")
    return {os.path.splitext(f.name)[0]: str(f) for f in root.iterdir()
            if f.name.endswith(".pt") and f.is_file()}


def shipped_or_path(given: str) -> str:
    """The packaged file when ``given`` names a shipped policy (``compact_seed0_border`` or
    ``compact_seed0_border.pt``) rather than a path that exists; else ``given`` unchanged. A
    path that exists, or one with a directory in it, always wins."""
    name = given[:-3] if given.endswith(".pt") else given
    if os.path.exists(given) or os.sep in given:
        return given
    return shipped_policies().get(name, given)


def export_policy(checkpoint: str, out: str, provenance: dict[str, Any] | None = None) -> dict:
    """Write the online networks of training ``checkpoint`` to the policy file ``out`` and its
    ``.json`` sidecar (checksum, configs, ``provenance``); returns the sidecar's content."""
    payload = load_checkpoint(checkpoint)
    config = payload.get("config", {})
    state = {k: v.detach().to(torch.float32).clone() if v.is_floating_point() else v.clone()
             for k, v in payload["agent"]["online"].items()}
    policy = {
        "format": FORMAT, "version": VERSION,
        "config": {k: config.get(k, {}) for k in ("model", "agent", "ablation")},
        "heightmap_size": int(payload["replay"]["shape"][0]),
        "iterations": int(payload["trainer"]["iteration"]),
        # the numerics it was trained with, kept where the model says auto (Agent._keep_numerics;
        # states without them were trained in fp32, NCHW)
        "numerics": {k: payload["agent"][k] for k in ("device_type", "precision", "channels_last")
                     if k in payload["agent"]},
        "online": state,
    }
    with atomic_file(out, "wb") as f:
        torch.save(policy, f)
    meta = {"file": os.path.basename(out), "sha256": sha256(out), "format": FORMAT,
            "version": VERSION, "iterations": policy["iterations"],
            "heightmap_size": policy["heightmap_size"], "config": policy["config"],
            "provenance": provenance or {}}
    with atomic_file(sidecar(out)) as f:
        json.dump(meta, f, indent=2, sort_keys=True)
        f.write("\n")
    return meta


def is_policy_file(path: str) -> bool:
    """True if ``path`` is a policy file (not a training checkpoint). Memory-mapped, so asking
    this of a 1 GB training checkpoint reads its header, not its replay buffer."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception:
        return False
    return isinstance(payload, dict) and payload.get("format") == FORMAT


def load_policy(path: str, verify: bool = True) -> dict[str, Any]:
    """Read a policy file; with ``verify`` and a ``.json`` sidecar, check its SHA-256 first."""
    if not os.path.isfile(path):
        raise PolicyFileError(f"policy file {path!r} does not exist")
    meta_path = sidecar(path)
    if verify and os.path.isfile(meta_path):
        with open(meta_path) as f:
            expected = json.load(f).get("sha256")
        if expected and sha256(path) != expected:
            raise PolicyFileError(f"policy file {path!r} does not match the SHA-256 in "
                                  f"{meta_path!r}: it was changed or damaged; restore it (git "
                                  "checkout, or reinstall the package)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise PolicyFileError(f"{path!r} cannot be read as a policy file "
                              f"({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise PolicyFileError(f"{path!r} is not a pushgrasp policy file")
    if payload.get("version") != VERSION:
        raise PolicyFileError(f"policy file {path!r} has version {payload.get('version')}; this "
                              f"pushgrasp reads version {VERSION}")
    return payload
