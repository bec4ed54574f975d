"""The greedy policy of a training checkpoint, for evaluation (exploration off).

``greedy_policy(cfg)`` loads ``cfg.checkpoint`` (a ``checkpoint.pt`` or the run directory that
holds one) with ``learning.agent.Agent.from_checkpoint`` and returns a :class:`GreedyPolicy`, a
callable from heightmaps to a :class:`Decision`: the action of eq. 40 and the Q maps it came from.
With
``model_from_checkpoint=true`` (default) the checkpoint's own model settings are used; otherwise
``cfg.model`` (e.g. to run on another device).

``learn_online=true`` gives an :class:`OnlineLearningPolicy` instead: VPG's test protocol, under
which VPG's (and so the paper's) test numbers were measured. During a run the policy keeps
learning from each executed action, one SGD step on that action alone (eqs 34, 41; the label's
future term from the frozen trained weights as target network, no replay), at
``online_learning_rate``; at the start of every run the trained weights and a fresh optimiser
are restored, so runs stay independent (VPG reloads its snapshot after each trial). As in VPG,
the step on action t lands after action t + 1 was chosen: selection t + 1 uses the maps of the
label's bootstrap, computed before the step. Without it (``learn_online=false``) a greedy policy
facing an unchanged scene repeats a failed grasp until the clearance rule ends the run.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pushgrasp.apps.config import SELECTION_RULES, EvalAppConfig
from pushgrasp.workcell import Action

if TYPE_CHECKING:
    import torch

    from pushgrasp.learning.agent import Agent
    from pushgrasp.learning.config import AgentConfig
    from pushgrasp.perception.heightmap import Heightmaps

CHECKPOINT_NAME = "checkpoint.pt"


@dataclass
class Decision:
    """A greedy choice and the Q maps behind it (each (36, H, W), or None if not computed)."""

    action: Action
    push_q: np.ndarray | None
    grasp_q: np.ndarray | None


Policy = Callable[["Heightmaps"], Decision]


def checkpoint_file(path: str) -> str:
    """The checkpoint file ``path`` names (a file, or a run directory holding checkpoint.pt)."""
    if os.path.isdir(path):
        path = os.path.join(path, CHECKPOINT_NAME)
    if not os.path.isfile(path):
        from pushgrasp.learning.policy_file import shipped_policies

        raise FileNotFoundError(f"checkpoint={path!r} does not exist: give a training "
                                f"checkpoint file, a run directory holding {CHECKPOINT_NAME}, "
                                f"a policy file, or the name of a shipped policy "
                                f"({', '.join(sorted(shipped_policies()))})")
    return path


class GreedyPolicy:
    """The frozen greedy policy of an agent (``learn_online=false``): ``reset()`` at the start of
    a run, ``__call__`` to choose, ``note_outcome`` after each action the run goes on from."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        self._rng = np.random.default_rng(0)  # unused with explore=False; select() takes one

    def reset(self) -> None:
        """A new run: the selection rules' memories of failed actions belong to the last one."""
        self.agent.forget_outcomes()

    def __call__(self, hm: Heightmaps) -> Decision:
        sel = self.agent.select(hm.color, hm.height, 0, self._rng, explore=False)
        return Decision(sel.action, sel.maps.get("push"), sel.maps.get("grasp"))

    def note_outcome(self, action: Action, executed: bool, grasp_success: bool,
                     change_detected: bool) -> None:
        """Tell the agent's selection rules how ``action`` went (``Agent.note_outcome``)."""
        self.agent.note_outcome(action, executed and grasp_success, change_detected)


class OnlineLearningPolicy(GreedyPolicy):
    """A greedy policy that learns from each executed action during a run (VPG's test protocol,
    see the module doc): as :class:`GreedyPolicy`, and ``learn`` after the action when the run
    goes on."""

    def __init__(self, agent: Agent, learning_rate: float) -> None:
        import copy

        if not learning_rate > 0:
            raise ValueError(f"online_learning_rate must be > 0, got {learning_rate}")
        super().__init__(agent)
        agent.cfg = copy.deepcopy(agent.cfg)
        agent.cfg.learning_rate, agent.cfg.lr_decay_at = float(learning_rate), []
        self._trained = {k: v.detach().clone() for k, v in agent.online.state_dict().items()}
        # online maps of the current state, from the bootstrap
        self._maps: dict[str, torch.Tensor] | None = None
        self._greedy: Action | None = None  # the greedy action on _maps (the bootstrap's argmax)
        self.reset()

    def reset(self) -> None:
        """The trained weights as online and target nets, a fresh optimiser, no cached maps."""
        a = self.agent
        a.online.load_state_dict(self._trained)
        a.sync_target()
        a.optimizer.state.clear()  # Agent.learn sets the rate (cfg.learning_rate) at each step
        a.updates, self._maps, self._greedy = 0, None, None
        super().reset()

    def __call__(self, hm: Heightmaps) -> Decision:
        sel = self.agent.select(hm.color, hm.height, 0, self._rng, explore=False, maps=self._maps,
                                greedy=self._greedy)
        self._maps = self._greedy = None
        return Decision(sel.action, sel.maps.get("push"), sel.maps.get("grasp"))

    def learn(self, hm: Heightmaps, action: Action, executed: bool, grasp_success: bool,
              change_detected: bool, hm_next: Heightmaps, object_lost: bool = False) -> float:
        """One SGD step on the executed action of ``hm`` (eq. 34 label from ``hm_next``; the run
        goes on, so the future term is kept unless ``no_change_future: zero`` drops it for a
        failed action that changed nothing; ``object_lost``: the action moved an object out of
        the workspace, which ``agent.lost_object_reward`` prices as in training); returns the
        label."""
        from pushgrasp.learning.agent import reward
        from pushgrasp.learning.networks import PRIMITIVES

        a = self.agent
        r = reward(action.primitive, executed, grasp_success, change_detected, a.cfg, a.ablation,
                   object_lost=object_lost)
        terminal = a.no_future(False, change_detected, grasp_success)
        nv, best, self._maps = a.bootstrap(hm_next.color, hm_next.height, terminal)
        self._greedy = a.action_at(best, self._maps)  # the next decision, found already
        label = float(a.labels([r], [nv], [terminal])[0])
        a.learn(hm.color, hm.height, [PRIMITIVES.index(action.primitive)], [action.rotation],
                [action.row], [action.col], [label])
        return label


def with_selection_rule(agent_cfg: AgentConfig, cfg: EvalAppConfig) -> AgentConfig:
    """``agent_cfg`` with the evaluation's selection rules (``SELECTION_RULES``) where they are
    given (not null), checked as ``agent.*`` settings are."""
    given = {k: getattr(cfg, k) for k in SELECTION_RULES}
    given = {k: v for k, v in given.items() if v is not None}
    if not given:
        return agent_cfg
    out = dataclasses.replace(agent_cfg, **given)
    try:
        out.validate()
    except ValueError as exc:
        raise ValueError(f"{exc} (given to the evaluation as "
                         f"{', '.join(f'{k}={v!r}' for k, v in given.items())})") from None
    return out


def greedy_policy(cfg: EvalAppConfig) -> Policy:
    """Heightmaps -> Decision, from the checkpoint of ``cfg`` (see module doc)."""
    from pushgrasp.learning.agent import Agent

    path = checkpoint_file(str(cfg.checkpoint))
    model = None if cfg.model_from_checkpoint else cfg.model
    agent = Agent.from_checkpoint(path, model=model, normalization=cfg.perception.normalize)
    agent.cfg = with_selection_rule(agent.cfg, cfg)
    print(f"[policy] {agent.describe()}", flush=True)
    if cfg.learn_online:
        print(f"[policy] learning online during each run (VPG's test protocol), lr "
              f"{float(cfg.online_learning_rate):g}; the trained weights are restored per run",
              flush=True)
        return OnlineLearningPolicy(agent, float(cfg.online_learning_rate))
    return GreedyPolicy(agent)
