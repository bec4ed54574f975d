"""Ray on two nodes: a head and a worker node on loopback (Ray's own test ``Cluster``).

* training: the actors are placed on the worker node (the head's CPUs are held by a placeholder
  while they start), train a few light iterations, then the worker node is removed; the learner
  must go on with both actors replaced on the head, the log contiguous, the throughput in the
  TensorBoard events;
* evaluation: ``workers=2`` with two CPUs per worker (one worker per node) gives the episodes of
  the single-process evaluation (the oracle, at the workers' one torch thread);
* an address nobody answers: one line, after ``ray.connect_timeout``.

The tiny light preset; they skip, saying why, without Ray.
"""

import json
import time

import pytest
import torch
from hydra import compose, initialize_config_module

ray = pytest.importorskip("ray", reason="Ray is not installed: pip install "
                          "'pushgrasp[distributed]' to run the distributed tests")

from pushgrasp.apps.config import CONFIG_MODULE, register, train_config  # noqa: E402

register()

TINY = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
        "model.trunk_stride=8", "model.device=cpu", "progress=false"]
NODE = {"num_cpus": 2, "object_store_memory": 80 * 1024 * 1024}


def compose_app(app, overrides):
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return compose(app, overrides=overrides)


def test_an_address_nobody_answers_fails_in_one_line_after_the_timeout(monkeypatch):
    import socket

    from pushgrasp.distributed.cluster import connect
    from pushgrasp.distributed.config import RayConfig

    with socket.socket() as s:  # a free loopback port, closed again: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=rf"^ray.address='127.0.0.1:{port}': no Ray head "
                                         rf"answered within ray.connect_timeout=1.5 s .*"
                                         rf"ray start --head --port={port}.*ray.address=local$"):
        # as in a fresh process (connect reuses a running Ray without dialling)
        monkeypatch.setattr(ray, "is_initialized", lambda: False)
        connect(RayConfig(address=f"127.0.0.1:{port}", connect_timeout=1.5), "workers=2")
    assert 1.5 <= time.monotonic() - t0 < 10.0
    with pytest.raises(ValueError, match="ray.connect_timeout must be > 0 s"):
        RayConfig(connect_timeout=0).validate()


@pytest.fixture(scope="module")
def two_nodes():
    """A head and a worker node of two CPUs each, this process connected as the driver; a local
    Ray that an earlier test left (``conftest.ray_local``) is restored after."""
    from ray.cluster_utils import Cluster

    from pushgrasp.distributed.cluster import start_local

    had_local = ray.is_initialized()
    if had_local:
        ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={**NODE, "include_dashboard": False})
    worker = cluster.add_node(**NODE)
    ray.init(address=cluster.address, logging_level="warning")
    cluster.wait_for_nodes()
    try:
        yield cluster, worker
    finally:
        ray.shutdown()
        cluster.shutdown()
        if had_local:
            start_local(num_cpus=2)


def node_of(handle) -> str:
    return ray.get(handle.__ray_call__.remote(
        lambda _self: ray.get_runtime_context().get_node_id()))


def test_eval_workers_on_two_nodes_give_the_single_process_episodes(tmp_path, two_nodes,
                                                                    eval_episodes):
    from pushgrasp.apps.train import run_train

    train_dir = tmp_path / "train"
    run_train(compose_app("train", [*TINY, "iterations=1", f"run_dir={train_dir}",
                                    "plot_every=0", "replay.capacity=4"]))
    rows = {}
    for workers in (0, 2):  # 2 CPUs per worker: one worker on each node
        out = tmp_path / f"eval{workers}"
        rows[workers] = eval_episodes(compose_app("eval", [
            *TINY, f"checkpoint={train_dir}", "scenarios=[challenging/00]", "runs=2",
            "max_actions=2", "qmap_pngs=0", f"output_dir={out}", f"workers={workers}",
            "ray.cpus_per_actor=2"]), out)[1]
    assert len({(r["scenario"], r["run"]) for r in rows[0]}) == 2
    assert rows[2] == rows[0]


def test_actors_on_the_worker_node_are_replaced_on_the_head_when_it_goes(tmp_path, two_nodes):
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from pushgrasp.apps.build import workcell_factory
    from pushgrasp.apps.plot import read_log
    from pushgrasp.apps.tensorboard import TrainingBoard, add_training_row
    from pushgrasp.apps.train import RunningStats, learning_config
    from pushgrasp.distributed.config import LearnerConfig, RayConfig
    from pushgrasp.distributed.learner import ApeXTrainer

    cluster, worker = two_nodes
    head_id = cluster.head_node.node_id
    run_dir = tmp_path / "run"
    cfg = train_config(compose_app("train", [*TINY, f"run_dir={run_dir}", "iterations=4",
                                             "plot_every=0", "replay.capacity=16",
                                             "trainer.actors=2", "scenario.n_objects=3"]))
    lc = learning_config(cfg, str(run_dir))
    perception = cfg.perception

    @ray.remote(num_cpus=2)
    class Placeholder:
        def ready(self) -> bool:
            return True

    hold = Placeholder.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
        head_id, soft=False)).remote()
    ray.get(hold.ready.remote())  # the head's two CPUs are taken: the actors start on the worker
    trainer = ApeXTrainer(lc, workcell_factory(cfg), RayConfig(), LearnerConfig(),
                          normalization=perception.normalize, change=perception.change)
    board = TrainingBoard(str(run_dir), window=2)
    stats = RunningStats(2)
    try:
        assert {node_of(h) for h in trainer.actor_handles} == {worker.node_id}

        def step():
            row = trainer.step()
            stats.add(row)
            add_training_row(board, row, stats, trainer)

        step()
        step()
        ray.kill(hold)
        t0 = time.monotonic()
        cluster.remove_node(worker)  # both actors go with it
        while trainer.iteration < 4:
            step()
        seconds_after_loss = time.monotonic() - t0
        assert {node_of(h) for h in trainer.actor_handles} == {head_id}
    finally:
        board.close()
        trainer.close()
    print(f"[two-node] 2 iterations after the node loss in {seconds_after_loss:.1f} s")
    rows = read_log(str(run_dir / "log.jsonl"))
    assert [r["iteration"] for r in rows] == list(range(4))  # contiguous, no duplicate
    events = [json.loads(line) for line in open(run_dir / "events.jsonl")]
    replaced = [e for e in events if e["event"] == "actor_replaced"]
    assert sorted(e["actor"] for e in replaced) == [0, 1]
    assert all(e["iteration"] >= 2 and e["generation"] == 1 for e in replaced)
    ckpt = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert ckpt["trainer"]["iteration"] == 4 and ckpt["replay"]["added"] == 4

    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    rate = acc.Scalars("throughput/transitions_per_s")
    assert [e.step for e in rate] == list(range(4)) and all(e.value > 0 for e in rate)
    assert acc.Scalars("throughput/actors_replaced")[-1].value == 2.0
