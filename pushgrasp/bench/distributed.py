"""``pushgrasp-bench suite=distributed``: Ape-X throughput on this machine, and its unit costs.

Rows (light preset, simulated workcells, a local Ray of this machine's CPUs):

- for N = 1 and 2 actors: transitions/s into the learner, learner updates/s, the learner's busy
  share, and the median step time of one actor (select, execute in MuJoCo, observe, label);
  measured over ``iterations`` transitions after ``warmup`` (actor start-up excluded);
- the unit costs of the scaling model of ``docs/DISTRIBUTED.md``: one replay insert (a 224 x 224
  transition), and one weight broadcast (``ray.put`` of the online weights, and one actor's
  fetch of them) for the light and the paper presets, with the bytes moved.

The learner's update cost itself is ``suite=learning``'s ("one training update"). Figures on a
shared 2-core CPU vary with the load of other processes: each row notes the load average.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

import numpy as np

from pushgrasp.bench.measurement import Measurement, seconds_per_call

SUITE = "distributed"
TINY_REPLAY = "replay.capacity=256"


def _compose(overrides: list[str]):
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from pushgrasp.apps.config import CONFIG_MODULE, register

    register()
    if GlobalHydra.instance().is_initialized():  # inside the pushgrasp-bench app
        return compose("train", overrides=overrides)
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=overrides)


def train_rates(actors: int, iterations: int, warmup: int, run_dir: str) -> dict:
    """Throughput of ``actors`` actors and the learner over ``iterations`` transitions."""
    from pushgrasp.apps.build import workcell_factory
    from pushgrasp.apps.config import train_config
    from pushgrasp.apps.train import learning_config
    from pushgrasp.distributed.config import LearnerConfig, RayConfig
    from pushgrasp.distributed.learner import ApeXTrainer

    cfg = train_config(_compose(["model=light", "model.device=cpu", f"run_dir={run_dir}",
                                 "progress=false", TINY_REPLAY,
                                 f"iterations={warmup + iterations}", f"trainer.actors={actors}",
                                 "trainer.checkpoint_every=100000"]))
    lc = learning_config(cfg, run_dir)
    perception = cfg.perception
    trainer = ApeXTrainer(lc, workcell_factory(cfg), RayConfig(), LearnerConfig(stats_every=1e9),
                          normalization=perception.normalize, change=perception.change)
    try:
        for _ in range(warmup):
            trainer.step()
        trainer.write_stats()  # the window starts after the warm-up
        rows = [trainer.step() for _ in range(iterations)]
        out = trainer.throughput(window=True)
    finally:
        trainer.close()
    out["actor_step_s"] = statistics.median(r["seconds_actor"] for r in rows)
    out["learner_s"] = statistics.median(r["seconds_learner"] for r in rows)
    return out


def replay_insert_seconds(quick: bool) -> float:
    from pushgrasp.learning.config import ReplayConfig
    from pushgrasp.learning.replay import ReplayBuffer

    rng = np.random.default_rng(0)
    buf = ReplayBuffer(ReplayConfig(capacity=64), (224, 224))
    color = rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)
    height = rng.uniform(0, 0.1, (224, 224)).astype(np.float32)
    nxt_c, nxt_h = color[::-1].copy(), height[::-1].copy()

    td = np.array([0.3])

    def insert() -> None:
        i = buf.add(color, height, "grasp", 3, 100, 100, 1.0, nxt_c, nxt_h, False, 0.5, 0)
        buf.update_priorities([i], td)

    return seconds_per_call(insert, repeat=5 if quick else 50, warmup=2)


def broadcast_costs(preset: str) -> dict:
    """Bytes, ``ray.put`` seconds and one remote fetch's seconds of the preset's online weights
    (the target network's are the same size, sent once per target sync)."""
    import ray

    from pushgrasp.distributed.actor import net_arrays
    from pushgrasp.learning.agent import Agent
    from pushgrasp.learning.config import ModelConfig, light_model

    model = light_model() if preset == "light" else ModelConfig()
    model.device = "cpu"
    payload = net_arrays(Agent(model).online)
    nbytes = sum(a.nbytes for a in payload.values())

    @ray.remote(num_cpus=0)
    def fetch(box: list[ray.ObjectRef]) -> float:
        t0 = time.perf_counter()
        for a in ray.get(box[0]).values():
            np.asarray(a).sum()  # touch every byte, as loading the weights does
        return time.perf_counter() - t0

    t0 = time.perf_counter()
    ref = ray.put(payload)
    t_put = time.perf_counter() - t0
    ray.get(fetch.remote([ray.put({})]))  # a warm worker
    t_fetch = statistics.median(ray.get(fetch.remote([ref])) for _ in range(3))
    return {"bytes": nbytes, "put_s": t_put, "fetch_s": t_fetch}


def run(quick: bool = False) -> list[Measurement]:
    from pushgrasp.distributed import require_ray

    ray = require_ray("pushgrasp-bench suite=distributed")
    started = not ray.is_initialized()
    if started:
        from pushgrasp.distributed.cluster import start_local

        start_local(os.cpu_count())
    note = f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    rows: list[Measurement] = []
    try:
        iterations, warmup = (4, 2) if quick else (24, 4)
        with tempfile.TemporaryDirectory(prefix="pushgrasp-bench-distributed-") as tmp:
            for n in (1, 2):
                t = train_rates(n, iterations, warmup, os.path.join(tmp, f"actors{n}"))
                label = f"actors={n} (light)"
                rows += [
                    Measurement(SUITE, f"{label}: transitions/s", t["transitions_per_s"], "1/s",
                                note=f"{iterations} transitions after {warmup}; {note}"),
                    Measurement(SUITE, f"{label}: learner updates/s", t["updates_per_s"], "1/s",
                                note=f"replay ratio {t['replay_ratio']:.2f}"),
                    Measurement(SUITE, f"{label}: learner busy share", t["learner_busy"], "",
                                note="update + replay insert time / wall time"),
                    Measurement(SUITE, f"{label}: one actor step (median)", t["actor_step_s"],
                                "s", note="select + sim + observe + label, in the actor"),
                    Measurement(SUITE, f"{label}: learner per transition (median)",
                                t["learner_s"], "s", note="replay insert + one update"),
                ]
        rows.append(Measurement(SUITE, "replay insert (224 x 224 transition)",
                                replay_insert_seconds(quick), "s", note=note))
        for preset in ("light",) if quick else ("light", "paper"):
            b = broadcast_costs(preset)
            rows += [
                Measurement(SUITE, f"{preset}: online weights broadcast size", b["bytes"] / 2**20,
                            "MiB", note="the target's, as large, once per target sync"),
                Measurement(SUITE, f"{preset}: ray.put of the weights", b["put_s"], "s",
                            note="once per learner.publish_every updates"),
                Measurement(SUITE, f"{preset}: one actor's fetch of the weights", b["fetch_s"],
                            "s", note=f"same node (shared memory); {note}"),
            ]
    finally:
        if started:
            ray.shutdown()
    return rows


if __name__ == "__main__":
    from pushgrasp.bench.measurement import format_table

    print(format_table(run(quick="--quick" in sys.argv)))
