"""The training loop of section 3.4.6 over a :class:`pushgrasp.workcell.Workcell`.

One iteration: observe s_t (kept from the previous iteration), select a_t (eq. 40,
epsilon-greedy), execute it, observe s_t+1, detect change (``perception.change``; a successful
grasp counts as a change, as in VPG), reward (eqs 42-45), label (eq. 34, target network), store
the transition in replay, and take one SGD step on the new transition plus ``replay.batch_size``
replayed ones (eqs 36-37), whose priorities are then updated with their new |TD errors|. The
scene is reset when ``workcell.needs_reset()`` gives a reason (empty workspace, object or arm out
of the workspace, a fault) or after ``no_change_reset`` consecutive actions without change.
A transition whose s_t+1 could not be observed (a camera fault, see ``Workcell.observe``) is not
stored and makes no update: its log row has ``label``, ``loss`` and ``td_error`` None.

Labels of replayed transitions are cached with the target network's version and recomputed only
after a target sync, so they always equal eq. 34 with the current theta^-.
With ``agent.future_value: double`` the online maps of s_t+1 are computed once, right after
the action: they give the label's argmax (double DQN) and are the next selection's maps (so that
selection uses theta from before this iteration's update; after a checkpoint they are recomputed,
as a resumed run must). Replay keeps that argmax, so a replayed label costs one target rotation.

Log: one row per iteration in ``run_dir/log.jsonl`` (or ``log.csv``), fields ``LOG_FIELDS``:
the action (primitive, pixel row/col, rotation, its Q), whether it was a random one, reward,
grasp success, change detected, label and loss of the update, epsilon, the scene-reset reason,
and the seconds spent in the workcell executing (sim or robot), in perception (observe and change
detection) and in the networks (selection, labels and the update; also apart, as
``seconds_select``, ``seconds_label`` (the new and the replayed labels' network passes; with
``future_value: double`` also the online maps of s' that the next selection reuses) and
``seconds_update``).

Checkpoints (``run_dir/checkpoint.pt``, see ``learning.checkpoint``) every ``checkpoint_every``
iterations, at the end, and on Ctrl-C (SIGINT: the current iteration finishes, a checkpoint is
written, ``run`` returns; a second Ctrl-C aborts at once without one). ``resume: true`` reloads
networks, target network, optimiser, replay, RNG states and counters, drops log rows written
after the checkpoint, and continues with the next iteration, so the log has neither gap nor
duplicate. The scene itself cannot be checkpointed: a resumed run starts from a fresh
``workcell.reset()``.

Two ways to drive it: ``run()`` (the whole loop), or ``step()`` per iteration from an app's own
loop (a progress bar), then ``close()``; a Ctrl-C during ``step()`` is held until the iteration
is whole and then raised as ``KeyboardInterrupt``. A transition after which the scene is reset is
an episode end: its label has no future term (``agent.bootstrap_on_reset``).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import signal
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from pushgrasp.atomic import atomic_file
from pushgrasp.learning.agent import Agent, Selection, reward
from pushgrasp.learning.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from pushgrasp.learning.config import LearningConfig
from pushgrasp.learning.policy_file import is_policy_file, load_policy, shipped_or_path
from pushgrasp.learning.replay import ReplayBuffer
from pushgrasp.learning.selection import selection_rules
from pushgrasp.perception.change import ChangeConfig, change_detected
from pushgrasp.perception.normalize import NormalizationConfig
from pushgrasp.workcell import RESET_OUT, view_geometry

# the model keys that shape the networks: a checkpoint or initial weights must agree on them
_MODEL_SHAPE_KEYS = ("trunk", "trunk_scale", "trunk_stride", "light_channels", "light_dilations",
                     "head_channels", "num_rotations", "batchnorm")

LOG_FIELDS = (
    "iteration", "scene", "primitive", "row", "col", "rotation", "q_value", "explored",
    "executed", "reward", "grasp_success", "change_detected", "label", "loss", "td_error",
    "epsilon", "objects_left", "reset_reason", "fault", "seconds_sim", "seconds_perception",
    "seconds_network", "seconds_total", "seconds_select", "seconds_label", "seconds_update",
)
NO_CHANGE = "no change"


@dataclass
class Acted:
    """What one executed action did: the outcome, s', eq. 45's change, the reward (eqs 42-45),
    the no-change streak after it and the reset reason (None while the episode goes on)."""

    outcome: Any
    next_state: Any
    changed: bool
    reward: float
    no_change_streak: int
    reset_reason: str | None
    seconds_perception: float


def act(workcell: Any, action: Any, state: Any, change_fn: Callable[[Any, Any, Any], bool],
        change_cfg: ChangeConfig, cfg: LearningConfig, no_change_streak: int) -> Acted:
    """Execute ``action`` from ``state`` and judge it, as the trainer and the Ray actors do: a
    successful grasp is a change; ``trainer.no_change_reset`` actions without one reset."""
    outcome = workcell.execute(action, state)
    t0 = time.perf_counter()
    nxt = workcell.observe()
    changed = bool(outcome.grasp_success) or bool(outcome.executed and change_fn(
        state, nxt, change_cfg))
    t_perc = time.perf_counter() - t0
    reason = workcell.needs_reset()
    r = reward(action.primitive, outcome.executed, outcome.grasp_success, changed, cfg.agent,
               cfg.ablation, object_lost=reason == RESET_OUT)
    streak = 0 if changed else no_change_streak + 1
    if reason is None and streak >= cfg.trainer.no_change_reset:
        reason = NO_CHANGE
    return Acted(outcome, nxt, changed, r, streak, reason, t_perc)


@dataclass
class Stepped:
    """One step up to the update (:func:`take_step`): the selection, what its action did, and
    the new transition's label (eq. 34) with the bootstrap's argmax and online maps of s'."""

    selection: Selection
    acted: Acted
    terminal: bool  # the label has no future term (agent.no_future; replay's ``done``)
    label: float
    next_action: np.ndarray | None  # future_value=double: the online argmax at s'
    next_maps: dict[str, torch.Tensor] | None  # future_value=double: the online maps of s'
    seconds_select: float
    seconds_label: float


def take_step(agent: Agent, workcell: Any, state: Any, iteration: int,
              rng: np.random.Generator, change_fn: Callable[[Any, Any, Any], bool],
              change_cfg: ChangeConfig, cfg: LearningConfig, no_change_streak: int,
              maps: dict[str, torch.Tensor] | None = None, greedy: Any = None) -> Stepped:
    """Select a_t at s_t (eq. 40, epsilon-greedy; ``maps``/``greedy`` as ``Agent.select``),
    execute and judge it (:func:`act`), tell the selection rules how it went (and forget them
    when the scene is reset), and label the transition (eq. 34): the step the trainer's
    iteration and the Ape-X actors share."""
    t0 = time.perf_counter()
    sel = agent.select(state.color, state.height, iteration, rng, maps=maps, greedy=greedy)
    t_select = time.perf_counter() - t0
    action = sel.action
    acted = act(workcell, action, state, change_fn, change_cfg, cfg, no_change_streak)
    outcome, nxt, changed = acted.outcome, acted.next_state, acted.changed
    done = acted.reset_reason is not None
    agent.note_outcome(action, bool(outcome.executed and outcome.grasp_success), changed)
    if done:
        agent.forget_outcomes()  # a new scene follows
    t0 = time.perf_counter()
    terminal = agent.no_future(done, changed, outcome.grasp_success)
    nv, next_action, next_maps = agent.bootstrap(nxt.color, nxt.height, terminal)
    label = float(agent.labels([acted.reward], [nv], [terminal])[0])
    return Stepped(sel, acted, terminal, label, next_action, next_maps, t_select,
                   time.perf_counter() - t0)


class RunLog:
    """Append-only per-iteration log, JSONL or CSV, truncatable to a checkpoint on resume."""

    def __init__(self, path: str, fmt: str, fields: tuple[str, ...] = LOG_FIELDS) -> None:
        self.path, self.fmt, self.fields = path, fmt, fields

    def rows(self) -> list[dict]:
        if not os.path.exists(self.path):
            return []
        with open(self.path, newline="") as f:
            text = f.read()
        if self.fmt == "jsonl":
            out = []
            for line in text.splitlines():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:  # a line cut short by a kill
                    break
            return out
        rows = list(csv.DictReader(io.StringIO(text)))
        return [r for r in rows if None not in r.values()]  # drop a cut-short last line

    def truncate(self, iterations: int) -> None:
        """Keep the rows of iterations < ``iterations`` only (atomic rewrite)."""
        keep = [r for r in self.rows() if int(r["iteration"]) < iterations]
        with atomic_file(self.path, newline="") as f:
            if self.fmt == "jsonl":
                for r in keep:
                    f.write(json.dumps(r) + "\n")
            else:
                w = csv.DictWriter(f, fieldnames=self.fields)
                w.writeheader()
                w.writerows(keep)

    def append(self, row: dict) -> None:
        new = not os.path.exists(self.path) or os.path.getsize(self.path) == 0
        with open(self.path, "a", newline="") as f:
            if self.fmt == "jsonl":
                f.write(json.dumps(row) + "\n")
            else:
                w = csv.DictWriter(f, fieldnames=self.fields)
                if new:
                    w.writeheader()
                w.writerow(row)


@dataclass
class TrainSummary:
    iterations: int  # iterations completed in total (including earlier runs when resumed)
    interrupted: bool  # stopped by Ctrl-C
    log_path: str
    checkpoint_path: str


def _plain(obj: Any) -> Any:
    """A config dataclass (or a mapping) -> plain dict for the checkpoint."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, Mapping):
        return dict(obj)
    raise TypeError(f"a checkpoint's config section is a dataclass or a mapping, got "
                    f"{type(obj).__name__}")


class Trainer:
    """Deep Q-learning of pushing and grasping over one workcell.

    ``workcell`` offers ``observe()``, ``execute(action, heightmaps)``, ``objects_left()``,
    ``needs_reset()`` and ``reset(n_objects)``. ``callback(row)`` is called after every iteration
    with its log row (a progress bar hook). ``change_fn(prev, cur, cfg)`` defaults to
    ``perception.change.change_detected``. A subclass that logs more fields sets ``log_fields``.
    """

    log_fields: tuple[str, ...] = LOG_FIELDS

    def __init__(self, cfg: LearningConfig, workcell: Any,
                 normalization: NormalizationConfig | None = None,
                 change: ChangeConfig | None = None,
                 change_fn: Callable[[Any, Any, Any], bool] | None = None,
                 callback: Callable[[dict], None] | None = None) -> None:
        cfg.validate()
        self.cfg, self.workcell = cfg, workcell
        self.change_cfg = change or ChangeConfig()
        self.change_fn = change_fn or change_detected
        self.callback = callback
        tc = cfg.trainer
        size, margin = view_geometry(workcell)
        self.agent = Agent(cfg.model, cfg.agent, cfg.ablation, normalization,
                           heightmap_size=size, seed=tc.seed,
                           rules=selection_rules(cfg.agent, cfg.model.num_rotations, workcell))
        self.agent.set_view(size, margin)
        self.replay = ReplayBuffer(cfg.replay, (size, size))
        self.rng = np.random.default_rng(tc.seed)
        self.iteration = 0
        self.scene = 0
        self.no_change_streak = 0
        os.makedirs(tc.run_dir, exist_ok=True)
        self.checkpoint_path = os.path.join(tc.run_dir, "checkpoint.pt")
        self.log = RunLog(os.path.join(tc.run_dir, f"log.{tc.log_format}"), tc.log_format,
                          self.log_fields)
        self._stop = False
        self._in_run = False
        self._consistent = True
        self._dirty = False
        self._state: Any = None  # current heightmaps; None: reset the scene at the next step
        self._maps: Any = None  # online Q maps of _state (future_value=double), else None
        self._greedy: Any = None  # the greedy action on _maps (bootstrap's argmax), else None
        if tc.resume:
            self._resume()  # a resumed run's weights come from its own checkpoint
        elif os.path.exists(self.log.path) and os.path.getsize(self.log.path) > 0:
            raise FileExistsError(f"{self.log.path} exists; set trainer.resume=true to continue "
                                  "that run, or choose a new trainer.run_dir")
        elif tc.init_weights:
            self._init_weights(shipped_or_path(tc.init_weights))

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint(self) -> None:
        """Write the full learner state atomically to ``run_dir/checkpoint.pt``."""
        self._dirty = False
        # the next selection recomputes the maps and its action, as a resumed run must
        self._maps = self._greedy = None
        save_checkpoint(self.checkpoint_path, {
            "config": {"model": _plain(self.cfg.model), "ablation": _plain(self.cfg.ablation),
                       "agent": _plain(self.cfg.agent), "replay": _plain(self.cfg.replay)},
            "agent": self.agent.state_dict(),
            "replay": self.replay.state_dict(),
            "trainer": {"iteration": self.iteration, "scene": self.scene,
                        "no_change_streak": self.no_change_streak,
                        "numpy_rng": self.rng.bit_generator.state,
                        "torch_rng": torch.get_rng_state()},
        })

    def _model_differs(self, payload: dict) -> list[tuple[str, Any]]:
        """The network-shaping model keys whose saved value differs from this run's."""
        saved = payload.get("config", {}).get("model", {})
        mine = _plain(self.cfg.model)
        return [(k, saved[k]) for k in _MODEL_SHAPE_KEYS if k in saved and saved[k] != mine[k]]

    def _init_weights(self, path: str) -> None:
        """Start this new run from the online weights of ``path`` (a policy file or a training
        checkpoint), the target network their copy; optimiser, replay and schedules start anew."""
        payload = load_policy(path) if is_policy_file(path) else load_checkpoint(path)
        differ = self._model_differs(payload)
        if differ:
            raise CheckpointError(f"trainer.init_weights={path!r} was trained with other model "
                                  f"settings {differ}; train with the same model preset")
        online = payload["online"] if "online" in payload else payload.get("agent", {}).get(
            "online")
        try:
            self.agent.online.load_state_dict(online)
        except (TypeError, RuntimeError) as exc:
            raise CheckpointError(f"trainer.init_weights={path!r} does not fit model "
                                  f"{self.cfg.model.name!r}: {str(exc).splitlines()[0]}") from None
        self.agent.sync_target()

    def _resume(self) -> None:
        payload = load_checkpoint(self.checkpoint_path)
        differ = self._model_differs(payload)
        if differ:
            raise CheckpointError(f"checkpoint {self.checkpoint_path!r} was trained with other "
                                  f"model settings {differ}; resume with the same model config")
        try:
            self.agent.load_state_dict(payload["agent"])
            self.replay.load_state_dict(payload["replay"])
        except (KeyError, RuntimeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {self.checkpoint_path!r} does not fit this run's "
                                  f"config: {exc}") from None
        t = payload["trainer"]
        self.iteration, self.scene = int(t["iteration"]), int(t["scene"])
        self.no_change_streak = int(t["no_change_streak"])
        self.rng.bit_generator.state = t["numpy_rng"]
        torch.set_rng_state(t["torch_rng"])
        self.log.truncate(self.iteration)

    # -- the loop ---------------------------------------------------------------------------
    def _labels_for(self, indices: np.ndarray) -> np.ndarray:
        """Eq. 34 labels of replayed slots under the current target network (cached)."""
        b = self.replay.get(indices)
        stale = b.label_version != self.agent.target_version
        labels = b.label.astype(np.float64)
        if stale.any():
            live = stale & ~b.done
            nv = np.zeros(len(indices))
            if self.cfg.agent.future_value == "double":  # one target rotation per label
                known = live & (b.next_action[:, 0] >= 0)
                if known.any():
                    nv[known] = self.agent.target_values_at(
                        b.next_color[known], b.next_height[known], b.next_action[known])
                live = live & ~known
            if live.any():
                nv[live] = self.agent.next_values(b.next_color[live], b.next_height[live])
            fresh = self.agent.labels(b.reward, nv, b.done)
            labels[stale] = fresh[stale]
            self.replay.set_labels(indices[stale], labels[stale], self.agent.target_version)
        return labels

    def _iterate(self, state: Any) -> tuple[dict, Any]:
        """Run one iteration from heightmaps ``state``; returns (log row, next state)."""
        t_start = time.perf_counter()
        agent, wc, it = self.agent, self.workcell, self.iteration
        step = take_step(agent, wc, state, it, self.rng, self.change_fn, self.change_cfg,
                         self.cfg, self.no_change_streak, maps=self._maps, greedy=self._greedy)
        sel, acted, terminal, label = step.selection, step.acted, step.terminal, step.label
        action, next_action, t_select = sel.action, step.next_action, step.seconds_select
        outcome, nxt, changed, r = acted.outcome, acted.next_state, acted.changed, acted.reward
        t_perc, reason = acted.seconds_perception, acted.reset_reason
        self.no_change_streak = acted.no_change_streak
        # with double DQN labels the online maps of s' serve the next selection too (made
        # before this update)
        self._maps = step.next_maps
        self._greedy = agent.action_at(next_action, self._maps)  # the next greedy action

        if outcome.unobserved:  # s' was not observed (Workcell.observe): nothing to store
            loss = td_error = label = None
            t_label, t_update = step.seconds_label, 0.0
        else:
            loss, td_error, t_label, t_update = self._store_and_learn(
                state, action, r, nxt, terminal, label, next_action, step.seconds_label)

        row = {
            "iteration": it, "scene": self.scene, "primitive": action.primitive,
            "row": int(action.row), "col": int(action.col), "rotation": int(action.rotation),
            "q_value": float(action.q_value), "explored": sel.explored,
            "executed": bool(outcome.executed), "reward": r,
            "grasp_success": bool(outcome.grasp_success), "change_detected": changed,
            "label": label, "loss": loss, "td_error": td_error,
            "epsilon": sel.epsilon, "objects_left": wc.objects_left(), "reset_reason": reason,
            "fault": outcome.fault, "seconds_sim": float(outcome.seconds),
            "seconds_perception": t_perc, "seconds_network": t_select + t_label + t_update,
            "seconds_total": 0.0, "seconds_select": t_select, "seconds_label": t_label,
            "seconds_update": t_update,
        }
        if reason is not None:
            wc.reset(self.cfg.trainer.n_objects)
            nxt = wc.observe()
            # maps of the scene before the reset (bootstrap_on_reset) are stale
            self._maps = self._greedy = None
            self.no_change_streak = 0
            self.scene += 1
        row["seconds_total"] = time.perf_counter() - t_start
        return row, nxt

    def _store_and_learn(self, state: Any, action: Any, r: float, nxt: Any, terminal: bool,
                         label: float, next_action: np.ndarray | None, seconds_label: float
                         ) -> tuple[float, float, float, float]:
        """Store the transition, then one update on it and a replayed batch; returns (loss,
        its TD error, seconds labelling, seconds updating)."""
        agent = self.agent
        t0 = time.perf_counter()
        new = self.replay.add(state.color, state.height, action.primitive, action.rotation,
                              action.row, action.col, r, nxt.color, nxt.height, terminal, label,
                              agent.target_version, next_action=next_action)
        replayed, weights = self.replay.sample(self.cfg.replay.batch_size, self.rng,
                                               exclude=[new])
        idx = np.concatenate([[new], replayed]).astype(np.int64)
        w = np.concatenate([[1.0], weights])
        labels = np.concatenate([[label], self._labels_for(replayed)]) if replayed.size else \
            np.array([label])
        t_label = seconds_label + time.perf_counter() - t0
        t0 = time.perf_counter()
        b = self.replay.get(idx)
        b.color[0], b.height[0] = state.color, state.height  # the exact, unquantised state
        result = agent.learn(b.color, b.height, b.primitive, b.rotation, b.row, b.col, labels, w)
        self.replay.update_priorities(idx, result.td_errors)
        return (result.loss, float(result.td_errors[0]), t_label,
                time.perf_counter() - t0)

    def _on_sigint(self, signum, frame) -> None:  # noqa: ARG002
        if self._stop:  # second Ctrl-C: give up at once (close() then writes no checkpoint)
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt
        self._stop = True
        print("[train] Ctrl-C: finishing this iteration, then writing a checkpoint "
              "(Ctrl-C again to abort without one)", flush=True)

    @property
    def log_path(self) -> str:
        return self.log.path

    def step(self) -> dict:
        """One whole iteration (the first call resets the scene); returns its log row.

        A Ctrl-C during the iteration is held until the iteration is complete (log row written,
        counters advanced, checkpoint if due), then raised as ``KeyboardInterrupt`` for the
        caller's loop; :meth:`close` writes the checkpoint. Inside :meth:`run` it stops the run.
        """
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, self._on_sigint) if main else None
        try:
            self._consistent = False
            if self._state is None:
                self.workcell.reset(self.cfg.trainer.n_objects)
                self._state = self.workcell.observe()
                self.no_change_streak = 0
            row, self._state = self._iterate(self._state)
            self.log.append(row)
            self.iteration += 1
            self._consistent = True
            self._dirty = True
            if self.iteration % self.cfg.trainer.checkpoint_every == 0:
                self.checkpoint()
            if self.callback is not None:
                self.callback(row)
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        if self._stop and not self._in_run:
            self._stop = False
            raise KeyboardInterrupt
        return row

    def close(self) -> None:
        """Write a checkpoint if anything happened since the last one (and the state is whole)."""
        if self._dirty and self._consistent:
            self.checkpoint()
        elif not self._consistent:
            print(f"[train] interrupted inside an iteration: {self.checkpoint_path} keeps the "
                  f"state after iteration {self.iteration}", flush=True)

    def run(self, iterations: int | None = None) -> TrainSummary:
        """Train until ``iterations`` (default ``trainer.iterations``) in total, or Ctrl-C."""
        total = self.cfg.trainer.iterations if iterations is None else iterations
        interrupted = False
        self._in_run = True
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, self._on_sigint) if main else None
        try:
            while self.iteration < total:
                self.step()
                if self._stop:
                    interrupted = True
                    self._stop = False
                    break
        finally:
            self._in_run = False
            if main:
                signal.signal(signal.SIGINT, previous)
            self.close()
        return TrainSummary(self.iteration, interrupted, self.log.path, self.checkpoint_path)
