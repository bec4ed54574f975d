"""Ape-X training over Ray actors (``trainer.actors > 0``), and ``trainer.actors = 0`` unchanged.

The Ray tests run on a local Ray of two CPUs (``conftest.ray_local``, torn down after) and
train the tiny light preset for a handful of iterations; they skip, saying why, without Ray.
"""

import json
import sys

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, workcell_factory
from pushgrasp.apps.config import CONFIG_MODULE, register, train_config
from pushgrasp.apps.plot import read_log
from pushgrasp.apps.train import learning_config, run_train
from pushgrasp.learning.config import TrainerConfig
from pushgrasp.learning.trainer import Trainer

register()

TINY = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
        "model.trunk_stride=8", "model.device=cpu", "progress=false", "plot_every=0",
        "replay.capacity=16"]


def train_cfg(run_dir, *overrides):
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return compose("train", overrides=[*TINY, f"run_dir={run_dir}", *overrides])


def test_actors_zero_is_the_single_process_loop(tmp_path):
    """The app with trainer.actors=0 runs exactly the Trainer over one workcell (same seed)."""
    app_dir, direct_dir = tmp_path / "app", tmp_path / "direct"
    run_train(train_cfg(app_dir, "iterations=3", "seed=3", "trainer.actors=0"))
    cfg = train_config(train_cfg(direct_dir, "iterations=3", "seed=3"))
    lc = learning_config(cfg, str(direct_dir))
    perception = cfg.perception
    cell = build_workcell(cfg, cfg.scenario, 3)
    with cell:
        Trainer(lc, cell, normalization=perception.normalize, change=perception.change).run()
    a = read_log(str(app_dir / "log.jsonl"))
    b = read_log(str(direct_dir / "log.jsonl"))
    assert len(a) == len(b) == 3
    for ra, rb in zip(a, b, strict=True):
        assert set(ra) == set(rb)
        assert {k: v for k, v in ra.items() if not k.startswith("seconds_")} == \
            {k: v for k, v in rb.items() if not k.startswith("seconds_")}  # all but wall times
    wa = torch.load(app_dir / "checkpoint.pt", weights_only=True)["agent"]["online"]
    wb = torch.load(direct_dir / "checkpoint.pt", weights_only=True)["agent"]["online"]
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def test_actors_without_ray_say_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ValueError, match=r"trainer.actors=2 needs Ray.*pushgrasp\[distributed\]"):
        run_train(train_cfg(tmp_path, "iterations=1", "trainer.actors=2"))
    with pytest.raises(ValueError, match="trainer.actors must be >= 0"):
        TrainerConfig(actors=-1).validate()
    with pytest.raises(ValueError, match="learner.updates_per_transition applies to"):
        run_train(train_cfg(tmp_path, "iterations=1", "learner.updates_per_transition=2"))


def test_two_actors_train_survive_a_kill_checkpoint_and_resume(tmp_path, ray_local):
    from pushgrasp.distributed.config import LearnerConfig, RayConfig
    from pushgrasp.distributed.learner import ApeXTrainer

    run_dir = tmp_path / "run"
    cfg = train_config(train_cfg(run_dir, "iterations=5", "trainer.actors=2",
                                 "trainer.checkpoint_every=2", "primitives=landing"))
    lc = learning_config(cfg, str(run_dir))
    perception = cfg.perception
    trainer = ApeXTrainer(lc, workcell_factory(cfg), RayConfig(),
                          LearnerConfig(publish_every=2), normalization=perception.normalize,
                          change=perception.change)
    try:
        # the learner relabels with the grasps its actors may select (primitives=landing)
        (landing,) = trainer.agent.rules  # learning.selection.landing.LandingCheck
        rule = landing.source
        assert rule is not None and rule.mode == "enclosing"
        assert rule.primitive.grasp_opening == "fit"
        trainer.step()
        trainer.step()
        victim = trainer.actor_handles[0]
        ray_local.kill(victim)  # mid-run: its pending step fails, a new actor takes the slot
        summary = trainer.run()
    finally:
        trainer.close()
    assert summary.iterations == 5 and not summary.interrupted
    events = [json.loads(line) for line in open(run_dir / "events.jsonl")]
    replaced = [e for e in events if e["event"] == "actor_replaced"]
    assert [e["actor"] for e in replaced] == [0] and replaced[0]["generation"] == 1
    rows = read_log(str(run_dir / "log.jsonl"))
    assert [r["iteration"] for r in rows] == list(range(5))
    assert {r["actor"] for r in rows} <= {0, 1} and all(r["updates"] == 1 for r in rows)
    assert all(np.isfinite(r["loss"]) for r in rows)
    stats = [json.loads(line) for line in open(run_dir / "throughput.jsonl")]
    assert stats[-1]["transitions"] == 5 and stats[-1]["replay_ratio"] == 1.0
    assert stats[-1]["actors_replaced"] == 1 and stats[-1]["weights_version"] >= 3
    ckpt = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert ckpt["trainer"]["iteration"] == 5 and ckpt["agent"]["updates"] == 5
    assert ckpt["replay"]["added"] == 5

    # resume through the app, still with two actors: the log continues without gap
    run_train(train_cfg(run_dir, "iterations=7", "trainer.actors=2", "resume=true"))
    rows = read_log(str(run_dir / "log.jsonl"))
    assert [r["iteration"] for r in rows] == list(range(7))
    ckpt = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert ckpt["trainer"]["iteration"] == 7 and ckpt["agent"]["updates"] == 7
    assert ray_local.is_initialized()  # the test's Ray is reused, not shut down by the run


def test_actor_step_takes_the_learner_weights_and_labels_with_its_target(tmp_path, monkeypatch):
    """An actor in this process (``ray.get`` of a boxed reference stubbed as the identity): it
    acts with the weights it was sent, labels by eq. 34 with the target it was sent, gives
    |y - Q(s, a)| as priority, and fetches nothing while the versions stay the same."""
    import types

    from pushgrasp.distributed.actor import ExperienceActor, net_arrays
    from pushgrasp.learning.agent import Agent

    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(get=lambda box: box))
    cfg = train_config(train_cfg(tmp_path, "iterations=1", "seed=0"))
    lc = learning_config(cfg, str(tmp_path))
    perception = cfg.perception
    learner = Agent(lc.model, lc.agent, lc.ablation, perception.normalize, seed=5)
    learner.sync_target()  # target version 1
    actor = ExperienceActor(0, 0, lc, workcell_factory(cfg), perception.normalize,
                            perception.change)
    try:
        tr = actor.act([net_arrays(learner.online)], 1, [net_arrays(learner.target)],
                       learner.target_version, 0)
        mine = actor.agent.online.state_dict()
        assert all(torch.equal(mine[k], v) for k, v in learner.online.state_dict().items())
        assert tr.label_version == 1 and tr.log["weights_version"] == 1
        nv = 0.0 if tr.done else float(learner.next_values(tr.next_color, tr.next_height)[0])
        assert tr.label == pytest.approx(float(learner.labels([tr.reward], [nv], [tr.done])[0]))
        assert tr.td_error == pytest.approx(abs(tr.label - tr.log["q_value"]))
        assert tr.color.shape == (224, 224, 3) and tr.height.shape == (224, 224)
        second = actor.act([None], 1, [None], 1, 1)  # same versions: a fetch would fail on None
        assert np.array_equal(second.color, tr.next_color) or tr.done  # it went on from s'
    finally:
        actor.close()


def test_an_actor_step_whose_next_state_was_not_seen_is_marked_unobserved(tmp_path, monkeypatch):
    """A camera that stops right after the action (``HardwareTimeout``, as a D435 whose stream
    stopped): the actor's transition says its s' was not observed, with the fault and the reset
    in its log, and the actor goes on from the recovered cell."""
    import types

    from pushgrasp.distributed.actor import ExperienceActor, net_arrays
    from pushgrasp.hal.interfaces import HardwareTimeout
    from pushgrasp.learning.agent import Agent

    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(get=lambda box: box))
    cfg = train_config(train_cfg(tmp_path, "iterations=1", "seed=0"))
    lc = learning_config(cfg, str(tmp_path))
    perception = cfg.perception
    learner = Agent(lc.model, lc.agent, lc.ablation, perception.normalize, seed=5)
    actor = ExperienceActor(0, 0, lc, workcell_factory(cfg), perception.normalize,
                            perception.change)
    camera = actor.workcell.camera
    read, reads = camera.read, []

    def stalls_on_the_second_read():
        reads.append(1)
        if len(reads) == 2:  # the first read after the first action
            raise HardwareTimeout("test camera: no frame within 2.0 s")
        return read()

    monkeypatch.setattr(camera, "read", stalls_on_the_second_read)
    try:
        tr = actor.act([net_arrays(learner.online)], 1, [net_arrays(learner.target)], 0, 0)
        assert not tr.observed
        assert tr.log["fault"].startswith("HardwareTimeout: test camera")
        assert tr.log["reset_reason"] == "fault"
        second = actor.act([None], 1, [None], 0, 1)  # the recovered cell, a new scene
        assert second.observed and second.log["fault"] is None
    finally:
        actor.close()


def test_the_learner_logs_an_unobserved_step_but_neither_stores_nor_learns_it(tmp_path,
                                                                               ray_local):
    """Fed a transition whose s' was not observed, the Ape-X learner writes its log row (fault
    and reset included) but adds nothing to the replay and makes no update; the next, observed
    transition is stored and learnt from as usual: no row lost, no transition written twice."""
    from pushgrasp.distributed.actor import Transition
    from pushgrasp.distributed.config import LearnerConfig, RayConfig
    from pushgrasp.distributed.learner import ApeXTrainer

    run_dir = tmp_path / "run"
    cfg = train_config(train_cfg(run_dir, "iterations=2", "trainer.actors=1"))
    lc = learning_config(cfg, str(run_dir))
    perception = cfg.perception
    rng = np.random.default_rng(0)

    def transition(observed: bool, fault: str | None) -> Transition:
        color = rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)
        height = rng.uniform(0.0, 0.05, (224, 224)).astype(np.float32)
        log = {"primitive": "grasp", "row": 100, "col": 90, "rotation": 3, "q_value": 0.2,
               "explored": False, "executed": True, "reward": 0.0, "grasp_success": False,
               "change_detected": False, "epsilon": 0.5, "objects_left": 10,
               "reset_reason": "fault" if fault else None, "fault": fault,
               "seconds_sim": 1.0, "seconds_perception": 0.01, "seconds_network": 0.1,
               "actor": 0, "weights_version": 0, "seconds_actor": 1.2}
        return Transition(color, height, "grasp", 3, 100, 90, 0.0, color, height, fault is not None,
                          0.0, 0, 0.2, log, observed=observed)

    fed = [transition(False, "HardwareTimeout: no frame"), transition(True, None)]
    trainer = ApeXTrainer(lc, workcell_factory(cfg), RayConfig(), LearnerConfig(),
                          normalization=perception.normalize, change=perception.change)
    trainer._next_transition = lambda: (fed.pop(0), 0)  # what the actor delivered
    try:
        faulted = trainer.step()
        assert len(trainer.replay) == 0 and trainer.agent.updates == 0
        assert faulted["fault"] == "HardwareTimeout: no frame" and faulted["updates"] == 0
        assert faulted["loss"] is None and faulted["label"] is None
        assert faulted["reset_reason"] == "fault"
        stored = trainer.step()
        assert len(trainer.replay) == 1 and trainer.agent.updates == 1
        assert stored["updates"] == 1 and np.isfinite(stored["loss"])
    finally:
        trainer.close()
    rows = read_log(str(run_dir / "log.jsonl"))
    assert [r["iteration"] for r in rows] == [0, 1]
    assert [r["fault"] for r in rows] == ["HardwareTimeout: no frame", None]
