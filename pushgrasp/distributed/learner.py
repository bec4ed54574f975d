"""The learner of ``trainer.actors = N`` (Ape-X, Horgan et al. 2018) over Ray actors.

N :class:`~pushgrasp.distributed.actor.ExperienceActor` s, each a simulated workcell with a CPU
copy of the online network, run the acting half of the loop of section 3.4.6 and send each
transition, labelled (eq. 34) and with its initial |TD error| (eq. 35), to this learner. The
learner runs in the driver process and owns what the single-process ``Trainer`` owns: the
replay (eqs 36-37), the online and target networks, the optimiser (on CUDA when present), the
run log and the checkpoints. :class:`ApeXTrainer` *is* a ``learning.trainer.Trainer`` whose
iteration is "receive one transition and learn from it"; ``step``, ``run``, ``close``,
``checkpoint`` and ``resume`` are the single-process ones (the checkpoint holds the same state).

Per transition received (one log row, ``iteration`` = transitions so far; a transition whose
s' was never observed, ``Transition.observed`` false after a camera fault, is logged but neither
stored nor learnt from, as in ``Trainer``):

1. it enters the replay with its actor's |TD error| as priority;
2. ``learner.updates_per_transition`` (on average) SGD steps follow; the first takes the new
   transition plus ``replay.batch_size`` replayed ones, as the paper's loop does. Its label is
   the actor's unless the learner's target network has been synced since, then it is
   recomputed (replay's label cache, as in ``Trainer``);
3. every ``learner.publish_every`` updates the online weights are put once in Ray's object
   store, and the target network's after each of its syncs (every ``agent.target_sync_every``
   updates); an actor fetches each on its next step after it changed.

An actor's next step is requested as soon as its transition arrives, so acting and learning
overlap. An actor that dies (``ray.kill``, a simulator fault it raises, its node lost) is
replaced by a fresh one in the same slot; ``events.jsonl`` and stderr record it, and the run
goes on. If the learner dies, so do its actors (Ray owns them through the driver); the last
checkpoint resumes the run with ``resume=true``.

Throughput (``throughput.jsonl``, a row every ``learner.stats_every`` seconds and at the end):
transitions/s in all and per actor, learner updates/s, the share of time the learner was busy,
the replay ratio (updates per transition), weight broadcasts and actor replacements.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np

from pushgrasp.distributed.actor import ExperienceActor, Transition, net_arrays
from pushgrasp.distributed.cluster import check_capacity, connect, disconnect, kill_actors
from pushgrasp.distributed.config import LearnerConfig, RayConfig, apex_epsilon
from pushgrasp.learning.config import LearningConfig
from pushgrasp.learning.trainer import LOG_FIELDS, Trainer
from pushgrasp.perception.change import ChangeConfig
from pushgrasp.perception.normalize import NormalizationConfig
from pushgrasp.workcell import WorkcellConfig

APEX_LOG_FIELDS = LOG_FIELDS + ("actor", "weights_version", "updates", "seconds_actor",
                                 "seconds_learner")


class _Counts(TypedDict):
    """Throughput counters since ``t0`` (``time.perf_counter()``): the whole run or a window."""

    t0: float
    transitions: int
    updates: int
    busy: float  # s the learner spent storing and learning
    per_actor: list[int]  # transitions delivered by each actor slot
    replaced: int  # actors restarted


@dataclass
class _Shape:
    shape: tuple[int, int]


class _LearnerSide:
    """The learner has no workcell: the scene lives in the actors. ``Trainer.step`` resets and
    observes it between iterations, which here does nothing. ``landing_check`` is the actors'
    (``Workcell.landing_rule``, None without one), so that relabelled futures range over the
    grasps the actors may select (``primitives.grasp_landing``)."""

    def __init__(self, size: int, margin: int, landing_check: Any = None) -> None:
        self.view = _Shape((size, size))
        self.cfg = WorkcellConfig(view_margin_pixels=margin)
        self.landing_check = landing_check

    def reset(self, n_objects: int | None = None) -> None:
        pass

    def observe(self) -> bool:
        return True


def _append_json(path: str, row: dict) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")


class ApeXTrainer(Trainer):
    """Deep Q-learning with ``cfg.trainer.actors`` Ray actors feeding this learner.

    ``workcell_factory(seed)`` builds an unconnected workcell; it runs inside each actor's
    process, so it must be picklable (a module-level function or a ``functools.partial``).
    """

    log_fields = APEX_LOG_FIELDS

    def __init__(self, cfg: LearningConfig, workcell_factory: Callable[[int], Any],
                 ray_cfg: RayConfig | None = None, learner: LearnerConfig | None = None,
                 normalization: NormalizationConfig | None = None,
                 change: ChangeConfig | None = None,
                 callback: Callable[[dict], None] | None = None) -> None:
        cfg.validate()
        self.ray_cfg, self.lcfg = ray_cfg or RayConfig(), learner or LearnerConfig()
        self.ray_cfg.validate()
        self.lcfg.validate()
        n = cfg.trainer.actors
        if n < 1:
            raise ValueError(f"trainer.actors={n}: the Ape-X learner needs at least one actor "
                             "(trainer.actors=0 is the single-process Trainer)")
        self._started_ray = connect(self.ray_cfg, f"trainer.actors={n}")
        self._handles: list[Any] = []
        self._closed = False
        try:
            import ray

            check_capacity(self.ray_cfg, n)
            self._remote = ray.remote(ExperienceActor).options(
                num_cpus=self.ray_cfg.cpus_per_actor, max_restarts=0)
            self._make = lambda slot, gen: self._remote.remote(
                slot, gen, cfg, workcell_factory, normalization, change,
                apex_epsilon(slot, n) if self.lcfg.actor_epsilon == "apex" else None)
            self._generation = [0] * n
            self._handles = [self._make(i, 0) for i in range(n)]
            size, margin = ray.get(self._handles[0].view_geometry.remote())
            landing = ray.get(self._handles[0].landing_rule.remote())
            super().__init__(cfg, _LearnerSide(int(size), int(margin), landing), normalization,
                             change, callback=callback)
        except BaseException:
            self._shutdown()
            raise
        run_dir = cfg.trainer.run_dir
        self.events_path = os.path.join(run_dir, "events.jsonl")
        self.throughput_path = os.path.join(run_dir, "throughput.jsonl")
        self._credit = 0.0
        self._since_publish = 0
        self._version = 0
        self._online_box: list = []
        self._target_box: list = []
        self._target_sent = -1
        self._pending: dict[Any, int] = {}
        self._delivered = [0] * n
        self._failed_starts = [0] * n
        self._stats: _Counts = {"t0": time.perf_counter(), "transitions": 0, "updates": 0,
                                "busy": 0.0, "per_actor": [0] * n, "replaced": 0}
        self._window: _Counts = {**self._stats, "per_actor": [0] * n}
        self._last_stats = time.perf_counter()
        self._event("start", actors=n, address=self.ray_cfg.address,
                    resumed_at=self.iteration if cfg.trainer.resume else None)
        self._publish()
        for slot in range(n):
            self._submit(slot)

    # -- actors -----------------------------------------------------------------------------
    @property
    def actor_handles(self) -> list[Any]:
        """The live Ray actor handles, by slot (for monitoring, or a test's ``ray.kill``)."""
        return list(self._handles)

    def _event(self, event: str, **fields: Any) -> None:
        _append_json(self.events_path, {"time": time.time(), "iteration": self.iteration,
                                        "event": event, **fields})

    def _publish(self) -> None:
        import ray

        self._online_box = [ray.put(net_arrays(self.agent.online))]
        self._version += 1
        self._since_publish = 0
        if self.agent.target_version != self._target_sent:
            self._target_box = [ray.put(net_arrays(self.agent.target))]
            self._target_sent = self.agent.target_version

    def _submit(self, slot: int) -> None:
        ref = self._handles[slot].act.remote(self._online_box, self._version, self._target_box,
                                             self._target_sent, self.iteration)
        self._pending[ref] = slot

    def _replace(self, slot: int, exc: BaseException) -> None:
        import ray

        reason = f"{type(exc).__name__}: {str(exc).strip().splitlines()[-1][:300]}" \
            if str(exc).strip() else type(exc).__name__
        if self._delivered[slot] == 0:
            self._failed_starts[slot] += 1
        else:
            self._failed_starts[slot] = 1
        if self._failed_starts[slot] > self.lcfg.max_failed_starts:
            raise RuntimeError(f"actor {slot} failed {self._failed_starts[slot]} times in a row "
                               f"without sending a transition; last error: {reason}")
        try:
            ray.kill(self._handles[slot])
        except Exception:  # already gone
            pass
        self._generation[slot] += 1
        self._handles[slot] = self._make(slot, self._generation[slot])
        self._delivered[slot] = 0
        self._stats["replaced"] += 1
        self._event("actor_replaced", actor=slot, generation=self._generation[slot],
                    reason=reason)
        print(f"[train] actor {slot} lost at iteration {self.iteration} ({reason}); replaced",
              file=sys.stderr, flush=True)
        self._submit(slot)

    def _next_transition(self) -> tuple[Transition, int]:
        """The first transition any actor delivers; its next step is requested at once."""
        import ray
        from ray.exceptions import RayError

        while True:
            ready, _ = ray.wait(list(self._pending), num_returns=1)
            ref = ready[0]
            slot = self._pending.pop(ref)
            try:
                tr = ray.get(ref)
            except RayError as exc:
                self._replace(slot, exc)
                continue
            self._delivered[slot] += 1
            self._failed_starts[slot] = 0
            self._submit(slot)
            return tr, slot

    # -- learning ---------------------------------------------------------------------------
    def _update(self, new: int | None, tr: Transition | None):
        """One SGD step: the new transition (if any) plus replayed ones (eqs 34-37)."""
        k = self.cfg.replay.batch_size
        if new is not None:
            replayed, weights = self.replay.sample(k, self.rng, exclude=[new])
            idx = np.concatenate([[new], replayed]).astype(np.int64)
            w = np.concatenate([[1.0], weights])
        else:
            idx, w = self.replay.sample(k + 1, self.rng)
        labels = self._labels_for(idx)
        b = self.replay.get(idx)
        if tr is not None:
            b.color[0], b.height[0] = tr.color, tr.height  # the exact, unquantised state
        result = self.agent.learn(b.color, b.height, b.primitive, b.rotation, b.row, b.col,
                                  labels, w)
        self.replay.update_priorities(idx, result.td_errors)
        self._since_publish += 1
        if self._since_publish >= self.lcfg.publish_every:
            self._publish()
        return result, float(labels[0])

    def _iterate(self, state: Any) -> tuple[dict, Any]:
        """Receive one transition, store it, learn from it; returns (log row, state)."""
        tr, slot = self._next_transition()
        t0 = time.perf_counter()
        first, label, loss, td = True, tr.label, None, tr.td_error
        updates = 0
        if tr.observed:
            new = self.replay.add(tr.color, tr.height, tr.primitive, tr.rotation, tr.row,
                                  tr.col, tr.reward, tr.next_color, tr.next_height, tr.done,
                                  tr.label, tr.label_version, next_action=tr.next_action)
            self.replay.update_priorities([new], [tr.td_error])  # Ape-X: the actor's priority
            self._credit += self.lcfg.updates_per_transition
        else:  # s' was not observed (Workcell.observe): logged, neither stored nor learnt
            new, label, td = None, None, None
        while tr.observed and self._credit >= 1.0 - 1e-9:
            self._credit -= 1.0
            result, lab = self._update(new if first else None, tr if first else None)
            if first:
                label, loss, td = lab, result.loss, float(result.td_errors[0])
            first = False
            updates += 1
        busy = time.perf_counter() - t0
        log = tr.log
        row = {"iteration": self.iteration, "scene": self.scene, **log, "label": label,
               "loss": loss, "td_error": td, "updates": updates,
               "seconds_network": log["seconds_network"] + busy, "seconds_learner": busy,
               "seconds_total": log["seconds_actor"] + busy}
        if log.get("reset_reason") is not None:
            self.scene += 1
        for s in (self._stats, self._window):
            s["transitions"] += 1
            s["updates"] += updates
            s["busy"] += busy
            s["per_actor"][slot] += 1
        if time.perf_counter() - self._last_stats >= self.lcfg.stats_every:
            self.write_stats()
        return row, True

    # -- throughput -------------------------------------------------------------------------
    def throughput(self, window: bool = False) -> dict:
        """Rates since the start (or since the last stats row, ``window=True``)."""
        s = self._window if window else self._stats
        wall = max(time.perf_counter() - s["t0"], 1e-9)
        return {"iteration": self.iteration, "seconds": wall,
                "transitions_per_s": s["transitions"] / wall,
                "transitions_per_s_per_actor": [c / wall for c in s["per_actor"]],
                "updates_per_s": s["updates"] / wall, "learner_busy": s["busy"] / wall,
                "replay_ratio": s["updates"] / max(s["transitions"], 1),
                "transitions": s["transitions"], "updates": s["updates"],
                "weights_version": self._version, "actors_replaced": self._stats["replaced"]}

    def write_stats(self) -> None:
        """Append the rates of the window since the last row to throughput.jsonl; start anew."""
        _append_json(self.throughput_path, {"time": time.time(), "window": True,
                                            **self.throughput(window=True)})
        n = len(self._handles)
        self._window = {"t0": time.perf_counter(), "transitions": 0, "updates": 0, "busy": 0.0,
                        "per_actor": [0] * n, "replaced": 0}
        self._last_stats = time.perf_counter()

    # -- the end ----------------------------------------------------------------------------
    def _shutdown(self) -> None:
        kill_actors(self._handles)
        self._handles = []
        self._pending = {}
        disconnect(self._started_ray)
        self._started_ray = False

    def close(self) -> None:
        """Checkpoint (as ``Trainer.close``), record the throughput, stop the actors."""
        if self._closed:
            return
        try:
            super().close()
            _append_json(self.throughput_path, {"time": time.time(), "window": False,
                                                **self.throughput()})
            self._event("stop")
        finally:
            self._closed = True
            self._shutdown()
