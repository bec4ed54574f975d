"""Rank-based prioritized experience replay (paper eqs 36-37).

Transition i is drawn with probability ``P(i) = D_i^alpha / sum_k D_k^alpha`` (eq. 36), where
``D_i = 1 / rank(i)`` (eq. 37) and rank 1 is the transition with the largest |TD error| (ties:
the older transition ranks first). ``alpha = 0`` is uniform replay. Optional importance weights
``w_i = (N P(i))^-beta / max_j (N P(j))^-beta`` (Schaul et al.) correct the bias; ``beta = 0``
turns them off (all 1). A new transition enters with the largest |TD error| so far, so it is
replayed soon; the trainer overwrites it with its measured |TD error| after its first update
(``update_priorities``), as it does for every replayed transition.

Storage is compact: colour as uint8 and height as uint16 in units of 0.1 mm (0 ... 6.5535 m;
heights are >= 0 m above the table). A transition's next state is usually the state of the
transition after it, so it is stored once: a next state is kept separately only when the scene
was reset in between (detected by comparing the stored arrays). It lives in memory or in
memory-mapped files (``storage: memmap``); numpy's zero-filled arrays and sparse files only take
memory for what has been written (sizes: docs/PERFORMANCE_NOTES.md, "Replay memory").
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from pushgrasp.learning.config import ReplayConfig

DEPTH_UNIT = 1.0e-4  # m per uint16 step (0.1 mm)
PRIMITIVE_CODES = {"push": 0, "grasp": 1}
PRIMITIVE_NAMES = ("push", "grasp")
_PENDING, _NEXT_SLOT = -2, -1


def quantize_height(height: np.ndarray) -> np.ndarray:
    """Height in metres -> uint16 in 0.1 mm, clipped to [0, 6.5535] m."""
    return np.clip(np.rint(np.asarray(height, dtype=np.float64) / DEPTH_UNIT), 0,
                   65535).astype(np.uint16)


def dequantize_height(q: np.ndarray) -> np.ndarray:
    return q.astype(np.float32) * np.float32(DEPTH_UNIT)


@dataclass
class Batch:
    """Transitions as arrays (B leading), heights in metres."""

    indices: np.ndarray
    color: np.ndarray  # (B, H, W, 3) uint8
    height: np.ndarray  # (B, H, W) float32
    next_color: np.ndarray
    next_height: np.ndarray
    primitive: np.ndarray  # (B,) 0 push, 1 grasp
    rotation: np.ndarray
    row: np.ndarray
    col: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    label: np.ndarray  # cached label y (eq. 34), valid where label_version matches
    label_version: np.ndarray
    next_action: np.ndarray  # (B, 4) online argmax at s' (primitive, rotation, row, col); -1: none


class ReplayBuffer:
    """A ring of at most ``cfg.capacity`` transitions with rank-based priorities."""

    def __init__(self, cfg: ReplayConfig, shape: tuple[int, int] = (224, 224)) -> None:
        cfg.validate()
        self.cfg = cfg
        self.shape = tuple(shape)
        cap, (h, w) = cfg.capacity, self.shape
        self.color = self._array("color", (cap, h, w, 3), np.uint8)
        self.depth = self._array("depth", (cap, h, w), np.uint16)
        self.next_color = self._array("next_color", (cap, h, w, 3), np.uint8)  # after resets
        self.next_depth = self._array("next_depth", (cap, h, w), np.uint16)
        self.primitive = np.zeros(cap, np.int8)
        self.rotation = np.zeros(cap, np.int16)
        self.row = np.zeros(cap, np.int16)
        self.col = np.zeros(cap, np.int16)
        self.reward = np.zeros(cap, np.float32)
        self.done = np.zeros(cap, bool)
        self.td = np.zeros(cap, np.float64)  # |TD error|, the ranking key
        self.stamp = np.zeros(cap, np.int64)  # insertion counter: age order and tie-break
        self.next_ref = np.full(cap, _PENDING, np.int64)
        self.label = np.zeros(cap, np.float32)
        self.label_version = np.full(cap, -1, np.int64)
        self.next_action = np.full((cap, 4), -1, np.int16)  # for double-DQN labels
        self.pending_color = np.zeros((h, w, 3), np.uint8)
        self.pending_depth = np.zeros((h, w), np.uint16)
        self.added = 0  # transitions ever added
        self.next_written = 0  # separate next states ever written

    def _array(self, name: str, shape: tuple, dtype) -> np.ndarray:
        if self.cfg.storage == "memmap":
            folder = self.cfg.memmap_dir
            if not folder:
                raise ValueError("replay.storage=memmap needs replay.memmap_dir (a directory path)")
            os.makedirs(folder, exist_ok=True)
            path = os.path.join(folder, f"replay_{name}.u8")
            return np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=shape)
        return np.zeros(shape, dtype)

    def __len__(self) -> int:
        return min(self.added, self.cfg.capacity)

    @property
    def newest(self) -> int:
        """Slot of the most recent transition."""
        if not self.added:
            raise IndexError("the replay buffer is empty")
        return (self.added - 1) % self.cfg.capacity

    # -- adding -----------------------------------------------------------------------------
    def add(self, color: np.ndarray, height: np.ndarray, primitive: str, rotation: int, row: int,
            col: int, reward: float, next_color: np.ndarray, next_height: np.ndarray,
            done: bool, label: float = 0.0, label_version: int = -1,
            next_action: np.ndarray | None = None) -> int:
        """Store one transition (s, a, r, s'); returns its slot. ``next_action``: the online
        network's greedy action at s' (primitive code, rotation, row, col), for double DQN."""
        if np.shape(height) != self.shape or np.shape(color) != (*self.shape, 3):
            raise ValueError(f"replay expects heightmaps of shape {self.shape}, got colour "
                             f"{np.shape(color)} and height {np.shape(height)}")
        if primitive not in PRIMITIVE_CODES:
            raise ValueError(f"primitive must be one of {PRIMITIVE_NAMES}, got {primitive!r}")
        cap = self.cfg.capacity
        q = quantize_height(height)
        color = np.asarray(color, dtype=np.uint8)
        if self.added:
            prev = self.newest
            if np.array_equal(q, self.pending_depth) and np.array_equal(color,
                                                                        self.pending_color):
                self.next_ref[prev] = _NEXT_SLOT
            else:  # the scene was reset: keep the previous next state on its own
                k = self.next_written % cap
                self.next_color[k] = self.pending_color
                self.next_depth[k] = self.pending_depth
                self.next_ref[prev] = k
                self.next_written += 1
        i = self.added % cap
        self.color[i] = color
        self.depth[i] = q
        self.primitive[i] = PRIMITIVE_CODES[primitive]
        self.rotation[i], self.row[i], self.col[i] = rotation, row, col
        self.reward[i], self.done[i] = reward, done
        self.td[i] = self.td[: len(self)].max() if self.added else 1.0
        self.stamp[i] = self.added
        self.next_ref[i] = _PENDING
        self.label[i], self.label_version[i] = label, label_version
        self.next_action[i] = -1 if next_action is None else np.asarray(next_action)
        self.pending_color[...] = np.asarray(next_color, dtype=np.uint8)
        self.pending_depth[...] = quantize_height(next_height)
        self.added += 1
        return i

    # -- reading ----------------------------------------------------------------------------
    def _next_state(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        ref = int(self.next_ref[i])
        if ref == _PENDING:
            return self.pending_color, self.pending_depth
        if ref == _NEXT_SLOT:
            j = (i + 1) % self.cfg.capacity
            return self.color[j], self.depth[j]
        return self.next_color[ref], self.next_depth[ref]

    def get(self, indices: np.ndarray | list[int]) -> Batch:
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"replay slots {idx.tolist()} out of range 0..{len(self) - 1}")
        nxt = [self._next_state(int(i)) for i in idx]
        return Batch(
            indices=idx, color=self.color[idx], height=dequantize_height(self.depth[idx]),
            next_color=np.stack([c for c, _ in nxt]) if nxt else np.zeros((0, *self.shape, 3)),
            next_height=(np.stack([dequantize_height(d) for _, d in nxt]) if nxt
                         else np.zeros((0, *self.shape), np.float32)),
            primitive=self.primitive[idx].astype(np.int64), rotation=self.rotation[idx].astype(
                np.int64), row=self.row[idx].astype(np.int64), col=self.col[idx].astype(np.int64),
            reward=self.reward[idx].copy(), done=self.done[idx].copy(),
            label=self.label[idx].copy(), label_version=self.label_version[idx].copy(),
            next_action=self.next_action[idx].astype(np.int64))

    # -- priorities (eqs 36-37) -------------------------------------------------------------
    def ranking(self) -> np.ndarray:
        """Live slots sorted by rank: largest |TD error| first, ties by age (older first)."""
        n = len(self)
        return np.lexsort((self.stamp[:n], -self.td[:n]))

    def probabilities(self) -> np.ndarray:
        """P(i) of eq. 36 for every live slot i, with D_i = 1 / rank(i) (eq. 37)."""
        n = len(self)
        order = self.ranking()
        p = np.empty(n, np.float64)
        d = np.arange(1, n + 1, dtype=np.float64) ** -self.cfg.alpha
        p[order] = d / d.sum()
        return p

    def sample(self, k: int, rng: np.random.Generator, exclude: list[int] | tuple = ()
               ) -> tuple[np.ndarray, np.ndarray]:
        """``k`` slots drawn with replacement by eq. 36 (slots in ``exclude`` never), and their
        importance weights (all 1 when ``beta = 0``)."""
        n = len(self)
        p = self.probabilities()
        if len(exclude):
            p[np.asarray(exclude, dtype=np.int64)] = 0.0
        total = p.sum()
        if k <= 0 or total <= 0:
            return np.zeros(0, np.int64), np.zeros(0, np.float64)
        p /= total
        idx = rng.choice(n, size=k, replace=True, p=p)
        if self.cfg.beta == 0:
            return idx, np.ones(k, np.float64)
        live = p[p > 0]
        w = (live.size * p[idx]) ** -self.cfg.beta
        return idx, w / ((live.size * live.min()) ** -self.cfg.beta)

    def update_priorities(self, indices: np.ndarray | list[int],
                          td_errors: np.ndarray | list[float]) -> None:
        """Set |TD error| of the given slots (the ranks follow at the next draw)."""
        idx = np.asarray(indices, dtype=np.int64)
        self.td[idx] = np.abs(np.asarray(td_errors, dtype=np.float64))

    def set_labels(self, indices: np.ndarray, labels: np.ndarray, version: int) -> None:
        idx = np.asarray(indices, dtype=np.int64)
        self.label[idx] = labels
        self.label_version[idx] = version

    # -- checkpointing (tensors and plain types only: loads with weights_only=True) ---------
    def state_dict(self) -> dict:
        n = len(self)
        refs = self.next_ref[:n]
        used = np.unique(refs[refs >= 0])  # separate next states still referenced

        def t(a: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(a))

        return {
            "capacity": self.cfg.capacity, "shape": list(self.shape), "added": self.added,
            "next_written": self.next_written, "next_index": t(used),
            "color": t(self.color[:n]), "depth": t(self.depth[:n]),
            "next_color": t(self.next_color[used]), "next_depth": t(self.next_depth[used]),
            "primitive": t(self.primitive[:n]), "rotation": t(self.rotation[:n]),
            "row": t(self.row[:n]), "col": t(self.col[:n]), "reward": t(self.reward[:n]),
            "done": t(self.done[:n]), "td": t(self.td[:n]), "stamp": t(self.stamp[:n]),
            "next_ref": t(refs), "label": t(self.label[:n]),
            "label_version": t(self.label_version[:n]), "next_action": t(self.next_action[:n]),
            "pending_color": t(self.pending_color), "pending_depth": t(self.pending_depth),
        }

    def load_state_dict(self, state: dict) -> None:
        if int(state["capacity"]) != self.cfg.capacity or tuple(state["shape"]) != self.shape:
            raise ValueError(f"checkpoint replay has capacity {state['capacity']} and shape "
                             f"{tuple(state['shape'])}; this run has replay.capacity="
                             f"{self.cfg.capacity} and shape {self.shape}")
        n = int(state["color"].shape[0])
        for name in ("color", "depth", "primitive", "rotation", "row", "col", "reward", "done",
                     "td", "stamp", "next_ref", "label", "label_version"):
            getattr(self, name)[:n] = state[name].numpy()
        if "next_action" in state:  # absent from checkpoints of older versions
            self.next_action[:n] = state["next_action"].numpy()
        used = state["next_index"].numpy()
        self.next_color[used] = state["next_color"].numpy()
        self.next_depth[used] = state["next_depth"].numpy()
        self.pending_color[...] = state["pending_color"].numpy()
        self.pending_depth[...] = state["pending_depth"].numpy()
        self.added = int(state["added"])
        self.next_written = int(state["next_written"])
