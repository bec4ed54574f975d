"""Configuration of the distributed mode, as dataclasses mirroring the ``ray:`` and ``learner:``
sections of ``conf/train.yaml`` (and ``ray:`` of ``conf/eval.yaml``). Importing this module does
not import Ray, so every app can read these sections whether or not the extra is installed.

- ``RayConfig.address``: ``local`` (default: start Ray on this machine, or use the instance a
  caller already started), ``auto`` (join the cluster this machine belongs to) or ``host:port``
  (a cluster's head node), which must answer within ``connect_timeout`` (30 s).
- ``LearnerConfig``: how the one learner consumes what ``trainer.actors`` actors send.

Choices where the design of Ape-X leaves room (each is a key):

- ``actor_epsilon: schedule`` (default): every actor explores with the paper's schedule
  ``max(epsilon_start * epsilon_decay^t, epsilon_end)`` at the run's global transition count t,
  so N actors explore as one run of the same length does and the learning curves keep their
  meaning. ``apex`` gives actor i of N the fixed ``0.4^(1 + 7 i / (N - 1))`` of Horgan et al.
  (2018), from 0.4 down to 0.4^8.
- ``updates_per_transition`` 1 (the paper's loop: one SGD step per new transition, on that
  transition plus ``replay.batch_size`` replayed ones). Below 1 some transitions enter replay
  with their actor's |TD error| as priority without an update of their own; above 1 the extra
  updates are replay-only batches of ``1 + replay.batch_size``.
- ``publish_every`` 10 updates between weight broadcasts to the actors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ACTOR_EPSILON = ("schedule", "apex")
_HOST_PORT = re.compile(r"^(ray://)?[A-Za-z0-9_.\-\[\]:]+:\d+$")


@dataclass
class RayConfig:
    """Where Ray runs: ``local``, ``auto`` or ``host:port``."""

    address: str = "local"
    num_cpus: int | None = None  # local only: CPUs Ray may use (null: all of this machine's)
    cpus_per_actor: float = 1.0  # CPUs reserved per actor (a workcell and its acting network)
    connect_timeout: float = 30.0  # s: host:port that does not answer by then is an error

    def validate(self) -> None:
        if self.address not in ("local", "auto") and not _HOST_PORT.match(str(self.address)):
            raise ValueError(f"ray.address={self.address!r} is not allowed; use local, auto or "
                             "host:port (the head node of a Ray cluster, e.g. 10.0.0.1:6379)")
        if self.num_cpus is not None and self.num_cpus < 1:
            raise ValueError(f"ray.num_cpus must be >= 1 or null, got {self.num_cpus}")
        if not self.cpus_per_actor > 0:
            raise ValueError(f"ray.cpus_per_actor must be > 0, got {self.cpus_per_actor}")
        if not self.connect_timeout > 0:
            raise ValueError(f"ray.connect_timeout must be > 0 s, got {self.connect_timeout}")


@dataclass
class LearnerConfig:
    """The learner of ``trainer.actors > 0`` runs (Ape-X): replay ratio, weight broadcast."""

    updates_per_transition: float = 1.0  # replay ratio; the paper's 1 new + 1 replayed per step
    publish_every: int = 10  # K: learner updates between weight broadcasts to the actors
    actor_epsilon: str = "schedule"  # schedule (the paper's, at the global count) | apex
    stats_every: float = 30.0  # seconds between rows of throughput.jsonl
    max_failed_starts: int = 3  # an actor slot failing this often in a row stops the run

    def validate(self) -> None:
        if not self.updates_per_transition > 0:
            raise ValueError(f"learner.updates_per_transition must be > 0, got "
                             f"{self.updates_per_transition}")
        if self.publish_every < 1:
            raise ValueError(f"learner.publish_every must be >= 1, got {self.publish_every}")
        if self.actor_epsilon not in ACTOR_EPSILON:
            raise ValueError(f"learner.actor_epsilon={self.actor_epsilon!r} is not allowed; "
                             f"choose one of {list(ACTOR_EPSILON)}")
        if not self.stats_every > 0:
            raise ValueError(f"learner.stats_every must be > 0 s, got {self.stats_every}")
        if self.max_failed_starts < 1:
            raise ValueError(f"learner.max_failed_starts must be >= 1, got "
                             f"{self.max_failed_starts}")


def apex_epsilon(i: int, n: int, base: float = 0.4, alpha: float = 7.0) -> float:
    """Ape-X's fixed exploration of actor ``i`` of ``n``: base^(1 + alpha i / (n - 1))."""
    return base ** (1.0 + alpha * i / (n - 1)) if n > 1 else base
