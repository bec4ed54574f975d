"""The deep Q-learning agent: action selection, rewards, labels, loss and the target network.

- Selection (eq. 40): the greedy action is the argmax over the push and the grasp Q maps
  together (eqs 38-39 per primitive); ``grasp_only`` uses the grasp map alone. Exploration is
  epsilon-greedy with ``epsilon_t = max(epsilon_start * epsilon_decay^t, epsilon_end)``. What a
  random action is (the paper does not say): ``exploration: primitive`` (default, VPG's code)
  picks the primitive at random and then that primitive's best pixel and rotation; ``uniform``
  picks primitive, rotation and pixel uniformly. With ``grasp_only`` and ``primitive``
  exploration there is nothing to randomise, as in VPG's grasping-only baseline. The options
  around the argmax (the object mask, the landing check, no-repeat, edge-first) are the
  selection rules of ``learning.selection``, one module each, composed as a list by
  ``selection_rules``; the object mask and the landing check also bound the labels' argmax.
- Rewards (eqs 42-45): 1 for a successful grasp, 0.5 for a push after which a change was
  detected (0 with ``no_push_reward``), otherwise 0; an action that was not executed earns 0.
- Labels (eq. 34): ``y = r + gamma * max_a Q_target(s', a)``, the max over every pixel and
  rotation of both primitives (grasp only with ``grasp_only``), computed by the target network
  with parameters theta^-, which is a copy of the online network refreshed every
  ``target_sync_every`` updates (C) and frozen in between. A transition after which the scene
  was reset has no future term (``bootstrap_on_reset: false``); with ``no_change_future: zero``
  (an option; VPG's trainer) neither has a failed action after which no change was detected.
  ``future_value: double`` (an option; the default is eq. 34) takes instead
  ``Q_target(s', a*)`` with ``a* = argmax_a Q_online(s', a)`` (double DQN, van Hasselt et al.
  2016): the online maps of s' are the next selection's, so an iteration needs one full network
  pass instead of two, and a replayed label one rotation of the target net instead of all of them.
  With the object mask or the landing check, the max and the argmax range over the actions
  they allow (``Agent.candidates``); no-repeat and edge-first are selection only.
- Loss (eq. 41): Huber (quadratic below |Q - y| = 1) on the executed pixel and rotation only;
  for a grasp optionally also on the rotation 180 degrees apart, which is the same parallel-jaw
  grasp (VPG). No other pixel contributes, so no other output receives gradient. The batch loss
  is the mean over transitions of ``w_i * (sum of the transition's Huber terms)`` with ``w_i`` the
  importance weights of replay (1 when off).
- Optimiser: SGD, lr 1e-4, momentum 0.9 (0 with ``sgd_no_momentum``), weight decay (see
  ``learning.config``); the rate stays constant unless ``lr_decay_at`` lists steps at which it
  is multiplied by ``lr_decay_factor`` (an option; set from the step count before every step, so
  a resumed run follows the same schedule).

Device and precision (``learning.device``): CUDA when present (``device: auto``).
``precision: auto`` uses bf16 autocast on CUDA and on CPUs with native bf16 (AMX tiles or
AVX-512 BF16), fp32 elsewhere (emulated bf16 is slower than fp32 on an AVX2 CPU: the figures
are in docs/PERFORMANCE_NOTES.md, "Network precision and layout");
``channels_last: auto`` goes with native bf16 (CUDA, AMX, AVX-512 BF16). ``Agent.describe()``
is the line the apps print at start-up. The fp32 path is always available and
``tests/test_learning_agent.py`` checks that bf16 chooses the same action as fp32.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import torch

from pushgrasp.learning.checkpoint import CheckpointError, load_checkpoint
from pushgrasp.learning.config import AblationConfig, AgentConfig, ModelConfig
from pushgrasp.learning.device import (  # noqa: F401 - re-exported, the agent's public API
    cpu_has_native_bf16,
    describe,
    resolve_channels_last,
    resolve_device,
    resolve_precision,
)
from pushgrasp.learning.networks import PRIMITIVES, PushGraspNet
from pushgrasp.learning.policy_file import is_policy_file, load_policy
from pushgrasp.learning.selection import Candidates, SelectionRule, selection_rules
from pushgrasp.learning.selection.argmax import best_of
from pushgrasp.perception.normalize import NormalizationConfig, normalize_color, normalize_depth
from pushgrasp.workcell import Action

Indices = Sequence[int] | np.ndarray  # one integer per transition of a batch
Values = Sequence[float] | np.ndarray  # one number per transition of a batch


def reward(primitive: str, executed: bool, grasp_success: bool, change_detected: bool,
           cfg: AgentConfig, ablation: AblationConfig, object_lost: bool = False) -> float:
    """Eqs 42-45: grasp success 1; push with a detected change 0.5; otherwise 0.

    ``object_lost``: the action moved an object out of the workspace (pushed, knocked or
    thrown out; not one a grasp lifted). The paper pays it as any other action;
    ``cfg.lost_object_reward`` (a departure, None by default) is what it earns instead."""
    if not executed:
        return 0.0
    if object_lost and cfg.lost_object_reward is not None:
        return cfg.lost_object_reward
    if primitive == "grasp":
        return cfg.grasp_reward if grasp_success else 0.0
    if ablation.no_push_reward:
        return 0.0
    return cfg.push_reward if change_detected else 0.0


def huber(error: torch.Tensor, delta: float = 1.0) -> torch.Tensor:
    """Eq. 41 elementwise: 0.5 e^2 where |e| < delta, else delta (|e| - 0.5 delta)."""
    a = error.abs()
    return torch.where(a < delta, 0.5 * error * error, delta * (a - 0.5 * delta))




@dataclass
class Selection:
    """An action, how it was chosen, and the Q maps it was chosen from."""

    action: Action
    explored: bool
    epsilon: float
    maps: dict[str, np.ndarray]  # primitive -> (k, H, W) float32, k = model.num_rotations


@dataclass
class LearnResult:
    loss: float
    q_values: np.ndarray  # Q(s, a) of each transition before the step
    td_errors: np.ndarray  # |y - Q(s, a)| (eq. 35), before the step


class Agent:
    """Online and target Q-networks with their optimiser."""

    def __init__(self, model: ModelConfig, agent: AgentConfig | None = None,
                 ablation: AblationConfig | None = None,
                 normalization: NormalizationConfig | None = None,
                 heightmap_size: int = 224, seed: int = 0,
                 rules: Sequence[SelectionRule] | None = None) -> None:
        self.model_cfg, self.cfg = model, agent or AgentConfig()
        self.ablation = ablation or AblationConfig()
        self.norm = normalization or NormalizationConfig()
        model.validate()
        self.cfg.validate()
        if self.norm.mode != "fixed":
            raise ValueError("the Q-networks need normalize.mode=fixed (constant statistics); "
                             f"got {self.norm.mode!r}")
        self.size = heightmap_size
        # pixels along each side of the heightmap that lie outside the workspace, where no action
        # goes (``workcell.view_margin_pixels``; :meth:`set_view`)
        self.view_margin = 0
        self.device = resolve_device(model.device)
        self.amp_dtype = resolve_precision(model.precision, self.device)
        pad_color = normalize_color(np.zeros((1, 1, 3), np.uint8), self.norm)[0, 0]
        pad_depth = float(normalize_depth(np.zeros((1, 1), np.float32), self.norm)[0, 0])
        gen_state = torch.random.get_rng_state()
        torch.manual_seed(seed)  # the networks' initial weights follow the run's seed
        self.online = PushGraspNet(model, heightmap_size, pad_color.tolist(), pad_depth)
        torch.random.set_rng_state(gen_state)
        self.online.to(self.device)
        self.channels_last = resolve_channels_last(model.channels_last, self.device,
                                                   model.precision, model.trunk)
        self.online.set_channels_last(self.channels_last)
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        self.target.eval()
        momentum = 0.0 if self.ablation.sgd_no_momentum else self.cfg.momentum
        self.optimizer = torch.optim.SGD(self.online.parameters(), lr=self.cfg.learning_rate,
                                         momentum=momentum, weight_decay=self.cfg.weight_decay)
        self.updates = 0  # optimiser steps taken
        # the selection rules around eq. 40 (``learning.selection``); without a workcell's
        # landing check unless given
        self.rules: list[SelectionRule] = list(
            selection_rules(self.cfg, model.num_rotations) if rules is None else rules)
        self.target_version = 0  # number of target syncs; labels cached per version

    # -- inputs -----------------------------------------------------------------------------
    @property
    def primitives(self) -> tuple[str, ...]:
        return ("grasp",) if self.ablation.grasp_only else PRIMITIVES

    def inputs(self, color: np.ndarray, height: np.ndarray) -> torch.Tensor:
        """Normalised network input (B, 4, H, W) from uint8 colour (B?, H, W, 3) and height (m)."""
        color, height = np.asarray(color), np.asarray(height, dtype=np.float32)
        if color.ndim == 3:
            color, height = color[None], height[None]
        if color.shape[1:3] != (self.size, self.size) or height.shape[1:] != (self.size,
                                                                                self.size):
            raise ValueError(f"heightmaps must be {self.size} x {self.size}; got colour "
                             f"{color.shape[1:3]} and height {height.shape[1:]}")
        c = torch.from_numpy(normalize_color(color, self.norm)).permute(0, 3, 1, 2)
        d = torch.from_numpy(normalize_depth(height, self.norm))[:, None]
        return torch.cat([c, d], 1).to(self.device)

    def set_view(self, heightmap_size: int, margin: int) -> None:
        """Take ``heightmap_size`` heightmaps whose outer ``margin`` pixels on every side lie
        outside the workspace (a workcell's ``view``, ``workcell.view_margin_pixels``): the
        networks see there, no action goes there. The weights are unchanged (fully convolutional
        networks); ``margin=0`` with the workspace's own size is the plain view."""
        if isinstance(margin, bool) or int(margin) != margin or margin < 0:
            raise ValueError(f"view margin must be a whole number of pixels >= 0, got {margin!r}")
        if not 2 * int(margin) < int(heightmap_size):
            raise ValueError(f"a view margin of {margin} px leaves no workspace in a "
                             f"{heightmap_size} px heightmap")
        if int(heightmap_size) != self.size:
            try:
                for net in (self.online, self.target):
                    net.set_heightmap_size(int(heightmap_size))
            except ValueError as exc:
                raise ValueError(f"a view margin of {margin} px gives {heightmap_size} px "
                                 f"heightmaps, which model {self.model_cfg.name!r} cannot take "
                                 f"({exc}); pick another workcell.view_margin_pixels (an even "
                                 f"number keeps a 224 px workspace divisible by 4)") from None
            self.size = int(heightmap_size)
        self.view_margin = int(margin)

    def describe(self) -> str:
        """Where the networks run and in which precision and layout (printed at start-up)."""
        return describe(self.device, self.amp_dtype, self.channels_last)

    def _autocast(self):
        if self.amp_dtype is None:
            return nullcontext()
        return torch.autocast(self.device.type, dtype=self.amp_dtype)

    # -- acting -----------------------------------------------------------------------------
    @torch.no_grad()
    def q_maps(self, color: np.ndarray, height: np.ndarray, network: str = "online"
               ) -> dict[str, torch.Tensor]:
        """Q maps (k, H, W) per primitive of one heightmap (k = ``model.num_rotations``), from the
        online or target net."""
        net = self.online if network == "online" else self.target
        was_training = net.training
        net.eval()
        x = self.inputs(color, height)
        with self._autocast():
            maps = net(x, self.primitives)
        net.train(was_training)
        return {p: m.float() for p, m in maps.items()}

    def epsilon(self, iteration: int) -> float:
        c = self.cfg
        return max(c.epsilon_start * c.epsilon_decay ** iteration, c.epsilon_end)

    def candidates(self, maps: dict[str, torch.Tensor], height: np.ndarray) -> Candidates:
        """The actions the rules that bound every choice allow on ``height`` (the view margin,
        the object mask, the landing check): exploration's and eq. 34's argmax range over these."""
        c = Candidates.of_view(maps, height, self.view_margin)
        for rule in self.rules:
            if not rule.selection_only:
                c = rule.restrict(c)
        return c

    def argmax(self, maps: dict[str, torch.Tensor], height: np.ndarray) -> Action:
        """Eq. 40 over the actions :meth:`candidates` allows: the labels' argmax."""
        return best_of(self.candidates(maps, height))

    def set_rules(self, rules: Sequence[SelectionRule]) -> None:
        """Select with ``rules`` (``learning.selection.selection_rules``) from now on: rules are
        built from an agent config once, so an agent given another ``cfg`` takes new ones here."""
        self.rules = list(rules)

    def note_outcome(self, action: Action, grasp_success: bool,
                     changed: bool | None = None) -> None:
        """Tell the selection rules how the selected ``action`` went (``changed``: a change was
        detected after it, eq. 45; None: not known)."""
        for rule in self.rules:
            rule.observe(action, grasp_success, changed)

    def forget_outcomes(self) -> None:
        """A new scene (a reset, a new evaluation run): the selection rules' memories of failed
        actions belong to the old one."""
        for rule in self.rules:
            rule.reset()

    def select(self, color: np.ndarray, height: np.ndarray, iteration: int,
               rng: np.random.Generator, explore: bool = True,
               maps: dict[str, torch.Tensor] | None = None,
               greedy: Action | None = None) -> Selection:
        """Epsilon-greedy action at ``iteration`` (``explore=False``: greedy, epsilon 0).

        The greedy action is eq. 40 over :meth:`candidates`, narrowed further by the
        selection-only rules, which may then override it. ``maps``: the online Q maps of this
        heightmap when already computed (``double`` labels); ``greedy``: :meth:`argmax` on
        those maps when already found (the argmax of :meth:`bootstrap`, :meth:`action_at`),
        which spares a second landing search.
        """
        if greedy is not None and maps is None:
            raise ValueError("select: greedy= is the greedy action on given maps; pass maps=")
        maps = self.q_maps(color, height) if maps is None else maps
        bounds = self.candidates(maps, height)
        eps = self.epsilon(iteration) if explore else 0.0
        explored = bool(explore and rng.random() < eps)
        if not explored:
            c = bounds
            for rule in self.rules:
                if rule.selection_only:
                    c = rule.restrict(c)
            if c is not bounds:  # the bootstrap's argmax may be a skipped action: search again
                greedy = None
            action = greedy if greedy is not None else best_of(c)
            for rule in self.rules:
                if rule.selection_only:
                    action = rule.override(action, c)
        elif self.cfg.exploration == "primitive":
            p = self.primitives[int(rng.integers(len(self.primitives)))]
            action = best_of(bounds.only(p))
        else:
            p = self.primitives[int(rng.integers(len(self.primitives)))]
            r = int(rng.integers(self.model_cfg.num_rotations))
            m = self.view_margin  # inside the workspace (the draw of [0, size) when m = 0)
            row, col = (int(v) for v in rng.integers(m, self.size - m, size=2))
            action = Action(p, r, row, col, float(maps[p][r, row, col]),
                            num_rotations=self.model_cfg.num_rotations)
        return Selection(action, explored, eps, {p: m.cpu().numpy() for p, m in maps.items()})

    # -- learning ---------------------------------------------------------------------------
    def next_values(self, colors: np.ndarray, heights: np.ndarray) -> np.ndarray:
        """max_a Q_target(s', a) over both primitives, every rotation and pixel, per state
        (over the actions :meth:`candidates` allows: the landing check, the object mask)."""
        colors, heights = np.asarray(colors), np.asarray(heights)
        if colors.ndim == 3:
            colors, heights = colors[None], heights[None]
        out = np.empty(len(colors), np.float64)
        for i in range(len(colors)):
            maps = self.q_maps(colors[i], heights[i], network="target")
            out[i] = self.argmax(maps, heights[i]).q_value
        return out

    @staticmethod
    def action_code(action: Action) -> np.ndarray:
        """(primitive code, rotation, row, col) of ``action``, as replay stores it."""
        return np.array([PRIMITIVES.index(action.primitive), action.rotation, action.row,
                         action.col], np.int64)

    @torch.no_grad()
    def target_values_at(self, colors: np.ndarray, heights: np.ndarray,
                         actions: np.ndarray) -> np.ndarray:
        """Q_target(s'_i, a_i) per state, ``actions`` (B, 4) as :meth:`action_code`: the future
        term of double DQN, ``Q_target(s', argmax_a Q_online(s', a))``, at one rotation each."""
        colors, heights = np.asarray(colors), np.asarray(heights)
        if colors.ndim == 3:
            colors, heights = colors[None], heights[None]
        actions = np.asarray(actions, np.int64).reshape(-1, 4)
        x = self.inputs(colors, heights)
        out = np.empty(len(actions), np.float64)
        self.target.eval()
        for code, name in enumerate(PRIMITIVES):
            sel = np.flatnonzero(actions[:, 0] == code)
            if sel.size == 0:
                continue
            a = torch.as_tensor(actions[sel])
            with self._autocast():
                q = self.target.net(name).q_at(x[torch.as_tensor(sel).to(self.device)], a[:, 1],
                                               a[:, 2], a[:, 3]).float()
            out[sel] = q.cpu().numpy()
        return out

    def bootstrap(self, color: np.ndarray, height: np.ndarray, done: bool
                  ) -> tuple[float, np.ndarray | None, dict[str, torch.Tensor] | None]:
        """The future term of a new transition's label at s' = (color, height): (value, the
        online argmax as :meth:`action_code` or None, the online maps of s' or None).

        0 after an episode end; eq. 34's max of the target maps (``target_max``); or, with
        ``double``, the target net at the online net's argmax, whose maps can serve the next
        selection."""
        if done:
            return 0.0, None, None
        if self.cfg.future_value != "double":
            return float(self.next_values(color, height)[0]), None, None
        maps = self.q_maps(color, height)
        best = self.action_code(self.argmax(maps, height))
        return float(self.target_values_at(color, height, best)[0]), best, maps

    @staticmethod
    def action_at(code: np.ndarray | None, maps: dict[str, torch.Tensor] | None
                  ) -> Action | None:
        """The :class:`Action` of ``code`` (as :meth:`action_code`) with its Q on ``maps``;
        None if either is None (:meth:`bootstrap` found no argmax)."""
        if code is None or maps is None:
            return None
        p, r, row, col = (int(v) for v in code)
        name = PRIMITIVES[p]
        return Action(name, r, row, col, float(maps[name][r, row, col]),
                      num_rotations=int(maps[name].shape[0]))

    def no_future(self, done: bool, change_detected: bool, grasp_success: bool) -> bool:
        """Whether a new transition's label has no future term: the scene was reset after it
        (unless ``bootstrap_on_reset``), or, with ``no_change_future: zero`` (VPG), the action
        failed and changed nothing. :meth:`labels` and replay take this flag as ``done``."""
        if done and not self.cfg.bootstrap_on_reset:
            return True
        return (self.cfg.no_change_future == "zero" and not change_detected
                and not grasp_success)

    def labels(self, rewards: Sequence[float] | np.ndarray,
               next_values: Sequence[float] | np.ndarray,
               done: Sequence[bool] | np.ndarray) -> np.ndarray:
        """Eq. 34: y = r + gamma * max_a Q_target(s', a); y = r where ``done`` says the label
        has no future term (:meth:`no_future`)."""
        r = np.asarray(rewards, np.float64)
        nv = np.asarray(next_values, np.float64)
        return r + np.where(np.asarray(done, bool), 0.0, self.cfg.gamma * nv)

    def loss_terms(self, color: np.ndarray, height: np.ndarray, primitive: Indices,
                   rotation: Indices, row: Indices, col: Indices,
                   labels: Values) -> tuple[torch.Tensor, torch.Tensor]:
        """(Huber sum per transition (B,), Q(s, a) at the executed rotation (B,)) on the online net.

        ``primitive``: 0 push, 1 grasp. Differentiable: only the executed pixels enter.
        """
        x = self.inputs(color, height)
        b = x.shape[0]
        k = self.model_cfg.num_rotations
        prim = torch.as_tensor(np.asarray(primitive), dtype=torch.long)
        rot = torch.as_tensor(np.asarray(rotation), dtype=torch.long)
        rows = torch.as_tensor(np.asarray(row), dtype=torch.long)
        cols = torch.as_tensor(np.asarray(col), dtype=torch.long)
        y = torch.as_tensor(np.asarray(labels), dtype=torch.float32, device=self.device)
        per = torch.zeros(b, device=self.device)
        q_exec = torch.zeros(b, device=self.device)
        for code, name in enumerate(PRIMITIVES):
            sel = (prim == code).nonzero().view(-1)
            if sel.numel() == 0:
                continue
            net = self.online.net(name)
            sym = name == "grasp" and self.cfg.grasp_symmetric_loss
            idx = torch.cat([sel, sel]) if sym else sel
            rr = torch.cat([rot[sel], (rot[sel] + k // 2) % k]) if sym else rot[sel]
            with self._autocast():
                q = net.q_at(x[idx.to(self.device)], rr, rows[idx], cols[idx]).float()
            m = sel.numel()
            terms = huber(q - y[idx.to(self.device)], self.cfg.huber_delta)
            dev_sel = sel.to(self.device)
            per = per.index_add(0, dev_sel, terms[:m] + (terms[m:] if sym else 0.0))
            q_exec = q_exec.index_add(0, dev_sel, q[:m])
        return per, q_exec

    def learn(self, color: np.ndarray, height: np.ndarray, primitive: Indices,
              rotation: Indices, row: Indices, col: Indices,
              labels: Values, weights: Values | None = None) -> LearnResult:
        """One SGD step on a batch of transitions with labels y; syncs the target every C steps."""
        self.online.train()
        per, q = self.loss_terms(color, height, primitive, rotation, row, col, labels)
        w = torch.ones_like(per) if weights is None else torch.as_tensor(
            np.asarray(weights), dtype=torch.float32, device=self.device)
        loss = (w * per).mean()
        if not torch.isfinite(loss):
            raise FloatingPointError(f"training loss is {float(loss)}; lower agent.learning_rate "
                                     "or check the heightmaps for NaN")
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        lr = self.cfg.learning_rate_at(self.updates)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.optimizer.step()
        self.updates += 1
        if self.updates % self.cfg.target_sync_every == 0:
            self.sync_target()
        qn = q.detach().cpu().numpy().astype(np.float64)
        return LearnResult(float(loss.detach()), qn, np.abs(np.asarray(labels, np.float64) - qn))

    def sync_target(self) -> None:
        """theta^- <- theta."""
        self.target.load_state_dict(self.online.state_dict())
        self.target_version += 1

    # -- checkpointing ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"online": self.online.state_dict(), "target": self.target.state_dict(),
                "optimizer": self.optimizer.state_dict(), "updates": self.updates,
                "target_version": self.target_version, "device_type": self.device.type,
                "precision": "fp32" if self.amp_dtype is None else "bf16",
                "channels_last": self.channels_last}

    @classmethod
    def from_checkpoint(cls, path: str, model: ModelConfig | None = None,
                        normalization: NormalizationConfig | None = None) -> Agent:
        """The agent of a training checkpoint or a policy file (``learning.policy_file``; its
        model, agent and ablation settings unless ``model`` is given, e.g. to pick another
        device), ready for ``select(explore=False)``."""
        policy = is_policy_file(path)
        payload = load_policy(path) if policy else load_checkpoint(path)
        saved = payload.get("config", {})
        try:
            model = model or ModelConfig(**saved["model"])
            agent_cfg = AgentConfig(**saved.get("agent", {}))
            ablation = AblationConfig(**saved.get("ablation", {}))
            size = int(payload["heightmap_size"] if policy else payload["replay"]["shape"][0])
        except (KeyError, TypeError) as exc:
            raise CheckpointError(f"checkpoint {path!r} lacks a usable config ({exc})") from None
        trained = int(saved["model"].get("num_rotations", model.num_rotations))
        if trained != model.num_rotations:  # no weight depends on it: loading would not fail
            raise CheckpointError(f"checkpoint {path!r} was trained with model.num_rotations="
                                  f"{trained}, not {model.num_rotations}: evaluate it with "
                                  f"model.num_rotations={trained} (or model_from_checkpoint=true)")
        agent = cls(model, agent_cfg, ablation, normalization, heightmap_size=size)
        try:
            if policy:  # weights only: the online nets, and the target as their copy
                agent.online.load_state_dict(payload["online"])
                agent.sync_target()
                agent._keep_numerics(payload.get("numerics", {}))
            else:
                agent.load_state_dict(payload["agent"])
        except (KeyError, RuntimeError) as exc:
            raise CheckpointError(f"checkpoint {path!r} does not fit model {model.name!r}: "
                                  f"{str(exc).splitlines()[0]}") from None
        return agent

    def load_state_dict(self, state: dict) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])
        self.target_version = int(state["target_version"])
        self._keep_numerics(state)

    def _keep_numerics(self, state: dict) -> None:
        """Where precision / layout are ``auto``, keep those the state was trained with on the same
        kind of device, so a resumed run continues exactly as it began. States without them were
        written when ``auto`` meant fp32 and NCHW on every CPU."""
        same = state.get("device_type", "cpu") == self.device.type
        if not same or (self.device.type != "cpu" and "precision" not in state):
            return
        if self.model_cfg.precision == "auto":
            self.amp_dtype = None if state.get("precision", "fp32") == "fp32" else torch.bfloat16
        cl = bool(state.get("channels_last", False))
        if self.model_cfg.channels_last == "auto" and cl != self.channels_last:
            self.channels_last = cl
            for net in (self.online, self.target):
                net.set_channels_last(cl)
                if not cl:
                    net.to(memory_format=torch.contiguous_format)

