"""Configuration of the learner, as dataclasses whose fields mirror the yaml files exactly.

- ``ModelConfig``    <- ``conf/model/{paper,light}.yaml``   (the Q-networks and where they run)
- ``AblationConfig`` <- ``conf/ablation/{full,grasp_only,no_push_reward,sgd_no_momentum}.yaml``
- ``AgentConfig``    <- the ``agent:`` section of the training config (DQN hyperparameters)
- ``ReplayConfig``   <- the ``replay:`` section (prioritized replay, eqs 36-37)
- ``TrainerConfig``  <- the ``trainer:`` section (the loop of section 3.4.6)

``LearningConfig`` bundles the five for callers that build a :class:`~pushgrasp.learning.trainer.
Trainer` from one object. Every ``validate()`` raises ``ValueError`` naming the bad key and the
allowed values, so a typo fails at start-up rather than deep inside torch.

Choices where the paper is silent or ambiguous (each is a config key):

- ``weight_decay`` default 2e-5 (VPG's code). The paper prints "2^-5" (= 0.03125) next to VPG's
  learning rate 1e-4, momentum 0.9 and discount 0.5, all identical to VPG, so "2^-5" is read as a
  typesetting of VPG's 2e-5; 0.03125 is available as ``weight_decay: 0.03125``.
- ``epsilon_decay`` default 0.99946: the paper decays exploration "from 0.5 to 0.1" over its 3000
  training iterations, and 0.5 * 0.99946^3000 = 0.1. VPG's rate is 0.9998 (reaches 0.1 only after
  8000 iterations).
- ``target_sync_every`` default 50 updates (the paper names C but gives no value; 3000 iterations
  make 60 syncs).
- ``alpha`` 0.7 (Schaul et al.'s rank-based setting); importance weights off (``beta: 0``).
- ``lr_decay_at`` empty (the paper keeps the learning rate constant): an option that multiplies
  the learning rate by ``lr_decay_factor`` at each listed optimiser step (the trainer takes one
  step per iteration, so these are iterations), against the late oscillation of
  docs/experiments/README.md.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

TRUNKS = ("densenet121", "light")
BATCHNORM_MODES = ("per_image", "batch")
DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("auto", "fp32", "bf16")
SWITCHES = ("auto", "on", "off")
EXPLORATION = ("primitive", "uniform")
FUTURE_VALUES = ("target_max", "double")
ACTION_MASKS = ("none", "objects")
NO_CHANGE_FUTURES = ("bootstrap", "zero")
LOG_FORMATS = ("jsonl", "csv")
STORAGE = ("memory", "memmap")


def _choice(section: str, key: str, value: object, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{section}.{key}={value!r} is not allowed; choose one of {list(allowed)}")


def _positive(section: str, key: str, value: float, allow_zero: bool = False) -> None:
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{section}.{key} must be {bound}, got {value}")


@dataclass
class ModelConfig:
    """The push and grasp Q-networks of section 3.4.2 (see ``learning.networks``)."""

    name: str = "paper"
    trunk: str = "densenet121"  # densenet121 (the paper) | light (a small FCN for CPUs)
    pretrained_weights: str | None = None  # local state-dict file for the trunks; never downloaded
    trunk_scale: float = 0.5  # heightmap resampled by this before the trunks (1, 0.5, 0.25, ...)
    trunk_stride: int = 16  # output stride of a trunk (densenet121: 8, 16, 32; light: 2^k)
    light_channels: list[int] = field(default_factory=lambda: [16, 32, 64])
    light_dilations: list[int] | None = None  # per light layer (None: all 1)
    head_channels: int = 64  # width of the first 1x1 conv of the head (VPG: 64)
    batchnorm: str = "per_image"  # per_image (train-mode BN at batch 1, as VPG) | batch
    num_rotations: int = 36
    rotation_chunk: int = 36  # rotations per batched trunk call (36 = all in one tensor op)
    device: str = "auto"  # auto (CUDA when present) | cpu | cuda
    precision: str = "auto"  # auto | fp32 | bf16 (autocast); auto: bf16 with native bf16 (CUDA,
    # AMX or AVX-512 BF16 CPUs), see learning.device
    channels_last: str = "auto"  # auto (CUDA; CPU: densenet121 in native bf16) | on | off

    def validate(self) -> None:
        s = "model"
        _choice(s, "trunk", self.trunk, TRUNKS)
        _choice(s, "batchnorm", self.batchnorm, BATCHNORM_MODES)
        _choice(s, "device", self.device, DEVICES)
        _choice(s, "precision", self.precision, PRECISIONS)
        _choice(s, "channels_last", self.channels_last, SWITCHES)
        inv = 1.0 / self.trunk_scale if self.trunk_scale > 0 else 0.0
        if not (0 < self.trunk_scale <= 1) or abs(inv - round(inv)) > 1e-9 or \
                (round(inv) & (round(inv) - 1)) != 0:
            raise ValueError(f"model.trunk_scale must be 1, 0.5, 0.25, ... (1/2^k), got "
                             f"{self.trunk_scale}")
        if self.trunk_stride < 1 or (self.trunk_stride & (self.trunk_stride - 1)) != 0:
            raise ValueError(f"model.trunk_stride must be a power of two, got {self.trunk_stride}")
        if self.trunk == "densenet121" and self.trunk_stride not in (8, 16, 32):
            raise ValueError(f"model.trunk_stride={self.trunk_stride} with trunk=densenet121: "
                             "choose 8, 16 or 32 (by dropping transition pools)")
        if self.trunk == "light":
            n_strided = self.trunk_stride.bit_length() - 1
            if not self.light_channels or n_strided > len(self.light_channels):
                raise ValueError(f"model.light_channels={list(self.light_channels)} has too few "
                                 f"layers for trunk_stride={self.trunk_stride}")
            dil = self.light_dilations
            if dil is not None and (len(dil) != len(self.light_channels) or min(dil) < 1):
                raise ValueError(f"model.light_dilations={list(dil)} must give one dilation >= 1 "
                                 f"per layer of model.light_channels={list(self.light_channels)}")
        _positive(s, "head_channels", self.head_channels)
        if self.num_rotations < 1 or self.num_rotations % 2:
            raise ValueError(f"model.num_rotations must be a positive even number, got "
                             f"{self.num_rotations}")
        _positive(s, "rotation_chunk", self.rotation_chunk)


@dataclass
class AblationConfig:
    """The paper's ablations (Fig. 14) as switches; ``full`` has all three off."""

    name: str = "full"
    grasp_only: bool = False  # select and learn with the grasp network alone
    no_push_reward: bool = False  # a push earns 0 even when it changes the scene
    sgd_no_momentum: bool = False  # plain SGD (momentum 0)

    def validate(self) -> None:
        pass


@dataclass
class AgentConfig:
    """Deep Q-learning hyperparameters (eqs 34, 35, 40-45)."""

    gamma: float = 0.5  # discount of the future term, eq. 34
    learning_rate: float = 1.0e-4
    momentum: float = 0.9
    weight_decay: float = 2.0e-5  # VPG; the paper prints 2^-5 (see module docstring)
    epsilon_start: float = 0.5
    epsilon_end: float = 0.1
    epsilon_decay: float = 0.99946  # per iteration: eps_t = max(start * decay^t, end)
    exploration: str = "primitive"  # primitive (VPG: random primitive, its best pixel) | uniform
    target_sync_every: int = 50  # C: updates between target-network syncs
    huber_delta: float = 1.0  # eq. 41 switches from quadratic to linear at |error| = 1
    grasp_symmetric_loss: bool = True  # also train the grasp at theta + 180 deg (same grasp)
    grasp_reward: float = 1.0  # eq. 42
    push_reward: float = 0.5  # eq. 43
    # what an action earns when it moved an object out of the workspace (pushed, knocked or
    # thrown out, not lifted): None (the paper: eqs 42-45 as for any action) | a number, e.g.
    # -0.5 (a departure: losing an object costs; see docs/experiments/training_recipe.md section 20)
    lost_object_reward: float | None = None
    bootstrap_on_reset: bool = False  # False: y = r when the scene is reset after the action
    # future term of the label: target_max (eq. 34: max_a Q_target(s', a)) | double (Q_target at
    # the online net's argmax, van Hasselt et al.'s double DQN; one network pass per iteration)
    future_value: str = "target_max"
    # label of a failed action after which no change was detected: bootstrap (eq. 34, the
    # paper) | zero (VPG's trainer: no future term, y = r = 0, so a grasp or push that changed
    # nothing is not worth half the next state's value)
    no_change_future: str = "bootstrap"
    # where actions may go: none (the paper: every pixel) | objects (pixels near something on
    # the table, as SPOT masks its actions; see pushgrasp.learning.agent)
    action_mask: str = "none"
    mask_height: float = 0.01  # m: a heightmap pixel above this holds an object
    grasp_mask_pixels: int = 5  # a grasp centre at most this many pixels (2 mm) from an object
    push_mask_pixels: int = 25  # a push start at most this many pixels from an object
    # selection only, labels unchanged: the best grasp centred on an object pixel within
    # edge_first_pixels of the workspace's border is taken instead of the greedy action when its
    # Q is at most edge_first_bonus below it, so objects at the edge are cleared before a grasp
    # next to them can knock them out; 0 = off (the paper;
    # docs/experiments/selection_rules.md section 21)
    edge_first_pixels: int = 0
    edge_first_bonus: float = 0.5
    # selection only, labels unchanged: after an action that failed and changed nothing (a grasp
    # that held nothing, a push or refused action after which no change was detected), the same
    # primitive within no_change_skip_pixels of its pixel (Chebyshev) and one rotation step of it
    # (a grasp: also the same jaw line 180 degrees apart) is not chosen again until a change is
    # detected or the scene is reset; 0 = off (the paper;
    # docs/experiments/selection_rules.md section 25)
    no_change_skip_pixels: int = 0
    # step schedule: lr * lr_decay_factor^(number of entries <= optimiser steps taken); [] = the
    # paper's constant rate
    lr_decay_at: list[int] = field(default_factory=list)
    lr_decay_factor: float = 0.1

    def learning_rate_at(self, updates: int) -> float:
        """The learning rate of optimiser step ``updates`` (0-based) under the step schedule."""
        passed = sum(1 for u in self.lr_decay_at if updates >= u)
        return self.learning_rate * self.lr_decay_factor ** passed

    def validate(self) -> None:
        s = "agent"
        if not 0 <= self.gamma < 1:
            raise ValueError(f"agent.gamma must be in [0, 1), got {self.gamma}")
        _positive(s, "learning_rate", self.learning_rate)
        _positive(s, "momentum", self.momentum, allow_zero=True)
        _positive(s, "weight_decay", self.weight_decay, allow_zero=True)
        for key in ("epsilon_start", "epsilon_end"):
            v = getattr(self, key)
            if not 0 <= v <= 1:
                raise ValueError(f"agent.{key} must be in [0, 1], got {v}")
        if not 0 < self.epsilon_decay <= 1:
            raise ValueError(f"agent.epsilon_decay must be in (0, 1], got {self.epsilon_decay}")
        _choice(s, "exploration", self.exploration, EXPLORATION)
        _choice(s, "future_value", self.future_value, FUTURE_VALUES)
        _choice(s, "action_mask", self.action_mask, ACTION_MASKS)
        _choice(s, "no_change_future", self.no_change_future, NO_CHANGE_FUTURES)
        for key in ("grasp_mask_pixels", "push_mask_pixels"):
            _positive(s, key, getattr(self, key), allow_zero=True)
        edge = self.edge_first_pixels
        if isinstance(edge, bool) or not isinstance(edge, int) or edge < 0:
            raise ValueError("agent.edge_first_pixels must be a whole number of heightmap pixels "
                             f"(0: off), got {self.edge_first_pixels!r}")
        skip = self.no_change_skip_pixels
        if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
            raise ValueError("agent.no_change_skip_pixels must be a whole number of heightmap "
                             f"pixels (0: off), got {self.no_change_skip_pixels!r}")
        bonus = self.edge_first_bonus
        if isinstance(bonus, bool) or not isinstance(bonus, (int, float)) or not bonus >= 0:
            raise ValueError("agent.edge_first_bonus must be a Q difference >= 0 (.inf: an edge "
                             f"grasp whenever one is allowed), got {bonus!r}")
        if self.target_sync_every < 1:
            raise ValueError(f"agent.target_sync_every must be >= 1, got "
                             f"{self.target_sync_every}")
        _positive(s, "huber_delta", self.huber_delta)
        lost = self.lost_object_reward
        if lost is not None and not (isinstance(lost, (int, float)) and math.isfinite(lost)):
            raise ValueError("agent.lost_object_reward must be null (the paper) or a finite "
                             f"number (e.g. -0.5), got {lost!r}")
        if not 0 < self.lr_decay_factor <= 1:
            raise ValueError(f"agent.lr_decay_factor must be in (0, 1], got {self.lr_decay_factor}")
        if any(not isinstance(u, int) or u < 1 for u in self.lr_decay_at):
            raise ValueError("agent.lr_decay_at must list optimiser steps >= 1 (e.g. [1500]), got "
                             f"{list(self.lr_decay_at)}")


@dataclass
class ReplayConfig:
    """Rank-based prioritized experience replay (eqs 36-37)."""

    capacity: int = 10000  # transitions kept; the oldest is dropped first
    alpha: float = 0.7  # prioritization exponent of eq. 36 (0 = uniform)
    beta: float = 0.0  # importance-weight exponent; 0 = no importance weights
    batch_size: int = 1  # replayed transitions learned from per iteration, besides the new one
    storage: str = "memory"  # memory | memmap (files under memmap_dir)
    memmap_dir: str | None = None

    def validate(self) -> None:
        s = "replay"
        if self.capacity < 2:
            raise ValueError(f"replay.capacity must be >= 2, got {self.capacity}")
        _positive(s, "alpha", self.alpha, allow_zero=True)
        _positive(s, "beta", self.beta, allow_zero=True)
        _positive(s, "batch_size", self.batch_size, allow_zero=True)
        _choice(s, "storage", self.storage, STORAGE)
        if self.storage == "memmap" and not self.memmap_dir:
            raise ValueError("replay.storage=memmap needs replay.memmap_dir (a directory path)")


@dataclass
class TrainerConfig:
    """The training loop of section 3.4.6."""

    iterations: int = 3000  # the paper's training length
    seed: int = 0
    run_dir: str = "."  # log and checkpoints are written here
    log_format: str = "jsonl"  # jsonl | csv
    checkpoint_every: int = 50  # K: iterations between checkpoints (and one on Ctrl-C / the end)
    resume: bool = False  # continue from run_dir/checkpoint.pt
    # a new run starts from these weights (a policy file, a checkpoint.pt, or the name of a
    # shipped policy: compact_seed0) instead of random ones: fine-tuning; replay, optimiser and
    # schedules start afresh. None: random (the paper)
    init_weights: str | None = None
    n_objects: int | None = None  # objects per scene reset (None: the workcell's default, 10)
    no_change_reset: int = 10  # reset after this many consecutive actions without change
    actors: int = 0  # 0: this process acts and learns; N > 0: N Ray actors (pushgrasp.distributed)

    def validate(self) -> None:
        s = "trainer"
        if self.iterations < 0:
            raise ValueError(f"trainer.iterations must be >= 0, got {self.iterations}")
        _choice(s, "log_format", self.log_format, LOG_FORMATS)
        if self.checkpoint_every < 1:
            raise ValueError(f"trainer.checkpoint_every must be >= 1, got "
                             f"{self.checkpoint_every}")
        if self.no_change_reset < 1:
            raise ValueError(f"trainer.no_change_reset must be >= 1, got {self.no_change_reset}")
        if self.actors < 0:
            raise ValueError(f"trainer.actors must be >= 0 (0: one process), got {self.actors}")
        # a resumed run takes its weights from its own checkpoint: the file may have moved since
        if self.init_weights is not None and not self.resume:
            from pushgrasp.learning.policy_file import shipped_or_path, shipped_policies

            if not os.path.isfile(shipped_or_path(str(self.init_weights))):
                raise ValueError(f"trainer.init_weights={self.init_weights!r} is not a file; "
                                 "give a policy file (pushgrasp-export), a run's checkpoint.pt, "
                                 "the name of a shipped policy ("
                                 f"{', '.join(sorted(shipped_policies()))}), or null to start "
                                 "from random weights")


@dataclass
class LearningConfig:
    """Everything the learner needs, in one object."""

    model: ModelConfig = field(default_factory=ModelConfig)
    ablation: AblationConfig = field(default_factory=AblationConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)

    def validate(self) -> None:
        for part in (self.model, self.ablation, self.agent, self.replay, self.trainer):
            part.validate()


def light_model() -> ModelConfig:
    """The ``light`` preset (mirrors ``conf/model/light.yaml``)."""
    return ModelConfig(name="light", trunk="light", trunk_scale=0.5, trunk_stride=8,
                       light_channels=[16, 32, 64], head_channels=32)
