"""An experience actor (Ape-X): a workcell of its own, a CPU copy of the online network for acting.

Each call of :meth:`ExperienceActor.act` runs one iteration of section 3.4.6 up to, and not
including, the update: select (eq. 40, epsilon-greedy), execute, observe, detect change,
reward (eqs 42-45), and label the transition with the actor's copy of the target network
(eq. 34). Its initial priority is ``|y - Q(s, a)|`` (eq. 35) with ``Q`` from the acting copy,
as in Ape-X, where actors compute the priorities of what they send. The scene is reset as in
the single-process loop (``workcell.needs_reset()`` or ``no_change_reset`` actions without
change).

An actor is stateless as far as the run is concerned: the learner's checkpoint holds
everything, and a replacement actor starts from a fresh scene and the latest weights. Its
random generator is seeded by ``(seed, slot, generation)``: a replacement does not replay its
predecessor's actions.

This class is plain Python; ``learner`` wraps it with ``ray.remote``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from pushgrasp.learning.agent import Agent
from pushgrasp.learning.config import LearningConfig
from pushgrasp.learning.selection import selection_rules
from pushgrasp.learning.trainer import take_step
from pushgrasp.perception.change import ChangeConfig, change_detected
from pushgrasp.perception.normalize import NormalizationConfig
from pushgrasp.workcell import view_geometry

if TYPE_CHECKING:  # ray is imported where it is used: this module loads without it
    from ray import ObjectRef


@dataclass
class Transition:
    """One step of an actor: (s, a, r, s', done), its label and priority, and its log fields."""

    color: np.ndarray  # (H, W, 3) uint8
    height: np.ndarray  # (H, W) float32, m
    primitive: str
    rotation: int
    row: int
    col: int
    reward: float
    next_color: np.ndarray
    next_height: np.ndarray
    done: bool  # the label has no future term (agent.no_future: a reset, or VPG's no-change rule)
    label: float  # eq. 34 with the actor's target copy of version ``label_version``
    label_version: int
    td_error: float  # initial priority |y - Q(s, a)| (eq. 35)
    log: dict  # the acting half of a log row (learning.trainer.LOG_FIELDS)
    next_action: Any = None  # agent.future_value=double: the online argmax at s' (replay keeps it)
    # False when s' was never observed (a camera fault after the action, Workcell.observe):
    # the learner logs the step but neither stores nor learns from it, as the Trainer does
    observed: bool = True


# a boxed reference is not fetched until the actor asks
WeightsBox = list["ObjectRef"]


def net_arrays(net: torch.nn.Module) -> dict[str, np.ndarray]:
    """A network's weights as numpy arrays (zero-copy in Ray's object store)."""
    return {k: v.detach().cpu().numpy() for k, v in net.state_dict().items()}


class ExperienceActor:
    """One workcell and an acting copy of the networks (see the module docstring)."""

    def __init__(self, slot: int, generation: int, cfg: LearningConfig,
                 workcell_factory: Callable[[int], Any],
                 normalization: NormalizationConfig | None = None,
                 change: ChangeConfig | None = None, epsilon: float | None = None) -> None:
        torch.set_num_threads(1)  # one core per actor (ray.cpus_per_actor)
        self.slot, self.generation = slot, generation
        self.cfg = cfg
        seq = np.random.SeedSequence([cfg.trainer.seed, slot, generation])
        seed = int(seq.generate_state(1)[0])
        self.workcell = workcell_factory(seed)
        self.workcell.connect()
        size, margin = view_geometry(self.workcell)
        agent_cfg = cfg.agent if epsilon is None else dataclasses.replace(
            cfg.agent, epsilon_start=epsilon, epsilon_end=epsilon, epsilon_decay=1.0)
        model = dataclasses.replace(cfg.model, device="cpu")
        self.agent = Agent(model, agent_cfg, cfg.ablation, normalization, heightmap_size=size,
                           seed=cfg.trainer.seed,
                           rules=selection_rules(agent_cfg, model.num_rotations, self.workcell))
        self.agent.set_view(size, margin)
        self.change_cfg = change or ChangeConfig()
        self.rng = np.random.default_rng(seed)
        self.version = -1  # of the online weights; the target's is agent.target_version
        self.agent.target_version = -1  # nothing loaded yet: the first step fetches both
        self.state: Any = None
        self.no_change_streak = 0

    def view_geometry(self) -> tuple[int, int]:
        """(heightmap side, view margin) in pixels (``workcell.view_geometry``)."""
        return view_geometry(self.workcell)

    def landing_rule(self) -> Any:
        """The workcell's picklable landing check (``Workcell.landing_rule``), None if it has
        none: the learner labels with the grasps this actor may select."""
        rule = getattr(self.workcell, "landing_rule", None)
        return rule() if callable(rule) else None

    def _load(self, online: WeightsBox, version: int, target: WeightsBox,
              target_version: int) -> None:
        """Fetch the online weights if newer than ours, the target's if synced since."""
        import ray

        if version != self.version:
            w = ray.get(online[0])
            self.agent.online.load_state_dict({k: torch.tensor(v) for k, v in w.items()})
            self.version = version
        if target_version != self.agent.target_version:
            w = ray.get(target[0])
            self.agent.target.load_state_dict({k: torch.tensor(v) for k, v in w.items()})
            self.agent.target_version = target_version

    def act(self, online: WeightsBox, version: int, target: WeightsBox, target_version: int,
            iteration: int) -> Transition:
        """One step with online weights ``version`` and target network ``target_version`` (both
        fetched only when they changed) at the run's global transition count ``iteration``."""
        t_start = time.perf_counter()
        self._load(online, version, target, target_version)
        agent, wc, tc = self.agent, self.workcell, self.cfg.trainer
        if self.state is None:
            wc.reset(tc.n_objects)
            self.state = wc.observe()
            self.no_change_streak = 0
        state = self.state
        step = take_step(agent, wc, state, iteration, self.rng, change_detected, self.change_cfg,
                         self.cfg, self.no_change_streak)  # the trainer's step
        sel, acted, terminal, label = step.selection, step.acted, step.terminal, step.label
        action, next_action = sel.action, step.next_action
        t_net = step.seconds_select + step.seconds_label
        outcome, nxt, changed, r = acted.outcome, acted.next_state, acted.changed, acted.reward
        t_perc, reason = acted.seconds_perception, acted.reset_reason
        self.no_change_streak = acted.no_change_streak
        done = reason is not None
        log = {"primitive": action.primitive, "row": int(action.row), "col": int(action.col),
               "rotation": int(action.rotation), "q_value": float(action.q_value),
               "explored": sel.explored, "executed": bool(outcome.executed), "reward": r,
               "grasp_success": bool(outcome.grasp_success), "change_detected": changed,
               "epsilon": sel.epsilon, "objects_left": wc.objects_left(), "reset_reason": reason,
               "fault": outcome.fault, "seconds_sim": float(outcome.seconds),
               "seconds_perception": t_perc, "seconds_network": t_net, "actor": self.slot,
               "weights_version": self.version}
        out = Transition(state.color, state.height, action.primitive, int(action.rotation),
                         int(action.row), int(action.col), r, nxt.color, nxt.height, terminal,
                         label, agent.target_version, abs(label - float(action.q_value)), log,
                         next_action, observed=not outcome.unobserved)
        if done:
            wc.reset(tc.n_objects)
            nxt = wc.observe()
            self.no_change_streak = 0
        self.state = nxt
        out.log["seconds_actor"] = time.perf_counter() - t_start
        return out

    def close(self) -> None:
        self.workcell.disconnect()
