"""Work spread over Ray workers, results in order: the runs of ``pushgrasp-eval workers=N``.

:class:`WorkerPool` starts N Ray actors, each of which builds its job once with ``make()`` (a
simulated world, the policy: seconds of set-up that a task per run would repeat) and then
applies it to the items it is handed; ``map`` returns the results in the order of the items, as
Ray's ``ActorPool`` hands them out. A worker that dies is restarted by Ray and its item retried
(``max_restarts``, ``max_task_retries``); an item's result must therefore depend on the item
alone, as an evaluation run does on its seed ``(seed, run)``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from pushgrasp.distributed.cluster import check_capacity, connect, disconnect, kill_actors
from pushgrasp.distributed.config import RayConfig

RETRIES = 2  # restarts of a dead worker, and retries of its item


class _Worker:
    def __init__(self, make: Callable[[], Callable[[Any], Any]]) -> None:
        import torch

        torch.set_num_threads(1)  # one core per worker (ray.cpus_per_actor)
        self.fn = make()

    def run(self, item: Any) -> Any:
        return self.fn(item)


class WorkerPool:
    """``workers`` Ray actors applying ``make()`` to items (see the module docstring)."""

    def __init__(self, make: Callable[[], Callable[[Any], Any]], workers: int,
                 ray_cfg: RayConfig | None = None, key: str = "workers") -> None:
        if workers < 1:
            raise ValueError(f"{key} must be >= 1 for Ray workers, got {workers}")
        self.ray_cfg = ray_cfg or RayConfig()
        self._started = connect(self.ray_cfg, f"{key}={workers}")
        self._actors: list[Any] = []
        try:
            import ray
            from ray.util import ActorPool

            check_capacity(self.ray_cfg, workers, key)
            remote = ray.remote(_Worker).options(num_cpus=self.ray_cfg.cpus_per_actor,
                                                 max_restarts=RETRIES, max_task_retries=RETRIES)
            self._actors = [remote.remote(make) for _ in range(workers)]
            self._pool = ActorPool(self._actors)
        except BaseException:
            self.close()
            raise

    def map(self, items: Iterable[Any]) -> Iterator[Any]:
        """The results of the items, in their order (as soon as each is ready in that order)."""
        return self._pool.map(lambda actor, item: actor.run.remote(item), list(items))

    def close(self) -> None:
        kill_actors(self._actors)
        self._actors = []
        disconnect(self._started)
        self._started = False

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
