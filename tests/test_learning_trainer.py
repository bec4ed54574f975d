"""Trainer: the loop over a synthetic workcell, log rows, resets, checkpoints, SIGKILL + resume,
Ctrl-C, corrupt checkpoints."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from pushgrasp.learning.agent import Agent
from pushgrasp.learning.checkpoint import CheckpointError, load_checkpoint
from pushgrasp.learning.config import (
    AblationConfig,
    AgentConfig,
    LearningConfig,
    ModelConfig,
    ReplayConfig,
    TrainerConfig,
)
from pushgrasp.learning.synthetic import SyntheticWorkcell
from pushgrasp.learning.trainer import LOG_FIELDS, NO_CHANGE, Trainer

SIZE = 64


def tiny_model() -> ModelConfig:
    return ModelConfig(name="tiny", trunk="light", trunk_scale=0.5, trunk_stride=4,
                       light_channels=[8, 8], head_channels=8, device="cpu", precision="fp32")


def config(run_dir, iterations=6, **trainer) -> LearningConfig:
    return LearningConfig(model=tiny_model(), agent=AgentConfig(target_sync_every=4),
                          replay=ReplayConfig(capacity=64, batch_size=2),
                          trainer=TrainerConfig(iterations=iterations, run_dir=str(run_dir),
                                                **trainer))


def cell(seed=0) -> SyntheticWorkcell:
    return SyntheticWorkcell(size=SIZE, n_objects=3, seed=seed, block_half=4, push_pixels=8)


def read_log(path) -> list[dict]:
    with open(path) as f:
        return [json.loads(line) for line in f]


class StillWorkcell(SyntheticWorkcell):
    """Nothing ever changes and nothing is ever grasped."""

    resets = 0

    def execute(self, action, heightmaps):
        from pushgrasp.workcell import Outcome

        return Outcome(action, (0.0, 0.0, 0.0), 0.0, True, False, 0.01, None)

    def reset(self, n_objects=None):
        self.resets += 1
        super().reset(n_objects)


def test_loop_logs_one_row_per_iteration_and_learns(tmp_path):
    rows = []
    t = Trainer(config(tmp_path, iterations=6, checkpoint_every=4), cell(), callback=rows.append)
    summary = t.run()
    assert summary.iterations == 6 and not summary.interrupted
    log = read_log(summary.log_path)
    assert [r["iteration"] for r in log] == list(range(6)) and rows == log
    for r in log:
        assert set(r) == set(LOG_FIELDS)
        assert r["primitive"] in ("push", "grasp") and 0 <= r["rotation"] < 36
        assert r["reward"] in (0.0, 0.5, 1.0) and np.isfinite(r["loss"])
        assert r["epsilon"] == pytest.approx(t.agent.epsilon(r["iteration"]))
        assert r["seconds_network"] > 0 and r["seconds_perception"] >= 0
        expected = 1.0 if r["grasp_success"] else (0.5 if r["primitive"] == "push" and
                                                   r["change_detected"] else 0.0)
        assert r["reward"] == expected
        if r["reset_reason"] is None:  # y = r + gamma * max Q_target(s'): > r for Q > 0
            assert r["label"] != r["reward"]
        else:
            assert r["label"] == r["reward"]
    assert len(t.replay) == 6 and t.agent.updates == 6 and t.agent.target_version == 1
    ck = torch.load(summary.checkpoint_path, weights_only=True)
    assert ck["trainer"]["iteration"] == 6


def test_reset_after_actions_without_change(tmp_path):
    wc = StillWorkcell(size=SIZE, n_objects=2, seed=0, block_half=4)
    wc.resets = 0
    t = Trainer(config(tmp_path, iterations=12, no_change_reset=5), wc)
    t.run()
    log = read_log(t.log_path)
    assert [r["reset_reason"] for r in log].count(NO_CHANGE) == 2
    assert [r["iteration"] for r in log if r["reset_reason"]] == [4, 9]
    assert all(r["reward"] == 0 and not r["change_detected"] for r in log)
    assert wc.resets == 3  # the start, and two resets
    assert [r["scene"] for r in log] == [0] * 5 + [1] * 5 + [2] * 2


def test_training_tells_the_selection_rules_each_outcome_and_forgets_at_a_reset(tmp_path):
    """With agent.no_change_skip_pixels the trainer reports every outcome to the agent: in a
    scene where nothing changes, no greedy action repeats one of the same scene (same primitive,
    pixel within 2, rotation within one step), and the memory starts again after each reset."""
    wc = StillWorkcell(size=SIZE, n_objects=2, seed=0, block_half=4)
    cfg = config(tmp_path, iterations=12, no_change_reset=5)
    cfg.agent = AgentConfig(target_sync_every=4, epsilon_start=0.0, epsilon_end=0.0,
                            no_change_skip_pixels=2)
    t = Trainer(cfg, wc)
    t.run()
    log = read_log(t.log_path)
    for scene in (0, 1):
        acts = [r for r in log if r["scene"] == scene]
        for i, a in enumerate(acts):
            for b in acts[:i]:
                d = min((a["rotation"] - b["rotation"]) % 36, (b["rotation"] - a["rotation"]) % 36)
                near = max(abs(a["row"] - b["row"]), abs(a["col"] - b["col"])) <= 2
                assert not (a["primitive"] == b["primitive"] and d <= 1 and near), (a, b)
    (no_repeat,) = t.agent.rules
    assert [(p, r, i, j) for p, r, i, j in no_repeat.failed] == [
        (r["primitive"], r["rotation"], r["row"], r["col"]) for r in log if r["scene"] == 2]


def test_grasp_only_ablation_never_pushes(tmp_path):
    cfg = config(tmp_path, iterations=5)
    cfg.ablation = AblationConfig(name="grasp_only", grasp_only=True)
    t = Trainer(cfg, cell())
    t.run()
    assert {r["primitive"] for r in read_log(t.log_path)} == {"grasp"}
    cfg2 = config(tmp_path / "m", iterations=1)
    cfg2.ablation = AblationConfig(name="sgd_no_momentum", sgd_no_momentum=True)
    assert Trainer(cfg2, cell()).agent.optimizer.param_groups[0]["momentum"] == 0.0


SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_learning_trainer import config, cell
    from pushgrasp.learning.trainer import Trainer

    def hook(row):
        print("done", row["iteration"], flush=True)
        if row["iteration"] == {pause}:
            print("PAUSE", flush=True)
            time.sleep(600)   # killed here, between iterations

    Trainer(config({run_dir!r}, iterations=12, checkpoint_every=4, seed=3), cell(3),
            callback=hook).run()
""")


def test_sigkill_then_resume_continues_the_log_without_gap_or_duplicate(tmp_path):
    run_dir = tmp_path / "run"
    script = SCRIPT.format(tests=os.path.dirname(__file__), pause=9, run_dir=str(run_dir))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.strip() == "PAUSE":
                break
        else:
            pytest.fail(f"the training subprocess ended early (rc {proc.wait()})")
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert len(read_log(run_dir / "log.jsonl")) == 10  # iterations 0..9 were logged
    ck = load_checkpoint(str(run_dir / "checkpoint.pt"))
    assert ck["trainer"]["iteration"] == 8  # the last checkpoint: after iteration 7

    t = Trainer(config(run_dir, iterations=12, checkpoint_every=4, seed=3, resume=True), cell(3))
    assert t.iteration == 8 and t.agent.updates == 8 and len(t.replay) == 8
    for name, p in t.agent.online.state_dict().items():  # the model equals the checkpoint
        assert torch.equal(p, ck["agent"]["online"][name]), name
    for name, p in t.agent.target.state_dict().items():
        assert torch.equal(p, ck["agent"]["target"][name]), name
    assert t.rng.bit_generator.state == ck["trainer"]["numpy_rng"]
    assert [r["iteration"] for r in read_log(t.log_path)] == list(range(8))  # 8, 9 dropped
    t.run()
    assert [r["iteration"] for r in read_log(t.log_path)] == list(range(12))
    assert t.agent.updates == 12 and len(t.replay) == 12


def test_ctrl_c_finishes_the_iteration_and_checkpoints(tmp_path):
    def hook(row):
        if row["iteration"] == 2:
            os.kill(os.getpid(), signal.SIGINT)

    t = Trainer(config(tmp_path, iterations=50, checkpoint_every=100), cell(), callback=hook)
    # SIGINT arrives while iteration 2 reports: the run stops once that iteration is whole
    summary = t.run()
    assert summary.interrupted and summary.iterations == 3
    assert load_checkpoint(summary.checkpoint_path)["trainer"]["iteration"] == summary.iterations
    # an app loop calling step() gets KeyboardInterrupt after a whole iteration
    t2 = Trainer(config(tmp_path / "app", iterations=50, checkpoint_every=100), cell())
    t2.step()
    t2.callback = hook
    t2.step()
    with pytest.raises(KeyboardInterrupt):
        t2.step()
    t2.close()
    assert load_checkpoint(t2.checkpoint_path)["trainer"]["iteration"] == 3


def test_corrupt_or_truncated_checkpoint_gives_a_clear_error(tmp_path):
    t = Trainer(config(tmp_path, iterations=2), cell())
    t.run()
    path = t.checkpoint_path
    data = open(path, "rb").read()
    with open(path, "wb") as f:
        f.write(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        Trainer(config(tmp_path, iterations=4, resume=True), cell())
    with open(path, "wb") as f:
        f.write(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="is not a checkpoint"):
        load_checkpoint(path)
    torch.save({"weights": torch.zeros(2)}, path)
    with pytest.raises(CheckpointError, match="not a pushgrasp training checkpoint"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="does not exist"):
        Trainer(config(tmp_path / "empty", iterations=4, resume=True), cell())
    with pytest.raises(FileExistsError, match="resume=true"):
        Trainer(config(tmp_path, iterations=4), cell())  # the log of the old run is there


def test_policy_loads_from_a_checkpoint(tmp_path):
    t = Trainer(config(tmp_path, iterations=2), cell())
    t.run()
    agent = Agent.from_checkpoint(t.checkpoint_path)
    hm = cell().observe()
    a1 = agent.select(hm.color, hm.height, 0, np.random.default_rng(0), explore=False).action
    a2 = t.agent.select(hm.color, hm.height, 0, np.random.default_rng(0), explore=False).action
    assert a1 == a2


def test_init_weights_starts_a_new_run_from_a_policy_file_or_a_checkpoint(tmp_path):
    """Fine-tuning: a new run with trainer.init_weights begins with exactly the given online
    weights (target their copy), iteration 0 and an empty replay; another model is refused by
    name, and so is a path that is not a file."""
    from pushgrasp.learning.policy_file import export_policy

    first = Trainer(config(tmp_path / "a", iterations=3), cell())
    first.run()
    policy = str(tmp_path / "p.pt")
    export_policy(first.checkpoint_path, policy)
    for source in (policy, first.checkpoint_path):
        run = tmp_path / f"ft_{os.path.basename(source)}"
        t = Trainer(config(run, iterations=2, init_weights=source), cell())
        assert t.iteration == 0 and len(t.replay) == 0
        for name, w in first.agent.online.state_dict().items():
            assert torch.equal(t.agent.online.state_dict()[name], w), name
            assert torch.equal(t.agent.target.state_dict()[name], w), name
        t.run()
        assert t.iteration == 2
    fresh = Trainer(config(tmp_path / "fresh", iterations=0), cell())  # random weights differ
    assert any(not torch.equal(fresh.agent.online.state_dict()[n], w)
               for n, w in first.agent.online.state_dict().items())
    other = config(tmp_path / "other", init_weights=policy)
    other.model.head_channels = 16
    with pytest.raises(CheckpointError, match="init_weights.*head_channels"):
        Trainer(other, cell())
    with pytest.raises(ValueError, match="init_weights.*not a file"):
        Trainer(config(tmp_path / "missing", init_weights=str(tmp_path / "nope.pt")), cell())
    # a shipped policy is taken by name (here refused for its other model, so it was found);
    # an unknown name lists the shipped ones
    with pytest.raises(CheckpointError, match=r"init_weights=.*models.compact_seed0\.pt.*other "
                                              "model"):
        Trainer(config(tmp_path / "by_name", init_weights="compact_seed0"), cell())
    with pytest.raises(ValueError, match="not a file.*shipped policy .*compact_seed0"):
        Trainer(config(tmp_path / "no_name", init_weights="no_such_policy"), cell())
    # resuming a fine-tuned run needs its own checkpoint only, not the file it started from
    os.remove(policy)
    again = Trainer(config(tmp_path / "ft_p.pt", iterations=3, init_weights=policy, resume=True),
                    cell())
    assert again.iteration == 2
    again.run()
    assert again.iteration == 3


def test_csv_log_resumes_and_drops_a_cut_short_line(tmp_path):
    from pushgrasp.learning.trainer import RunLog

    t = Trainer(config(tmp_path, iterations=3, log_format="csv", checkpoint_every=2), cell())
    t.run()
    log = RunLog(t.log_path, "csv")
    assert [int(r["iteration"]) for r in log.rows()] == [0, 1, 2]
    with open(t.log_path, "a") as f:
        f.write("3,0,push")  # a row cut short by a kill
    assert len(log.rows()) == 3
    t2 = Trainer(config(tmp_path, iterations=5, log_format="csv", resume=True), cell())
    t2.run()
    assert [int(r["iteration"]) for r in log.rows()] == [0, 1, 2, 3, 4]


def test_a_failed_save_leaves_the_previous_checkpoint_whole(tmp_path, monkeypatch):
    from pushgrasp.learning import checkpoint as ck

    t = Trainer(config(tmp_path, iterations=2), cell())
    t.run()
    before = open(t.checkpoint_path, "rb").read()

    def broken_save(obj, f):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(ck.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        t.checkpoint()
    assert open(t.checkpoint_path, "rb").read() == before
    assert [p for p in os.listdir(tmp_path) if p.endswith(".tmp")] == []


def test_memory_mapped_replay_trains_and_resumes(tmp_path):
    cfg = config(tmp_path, iterations=3)
    cfg.replay = ReplayConfig(capacity=16, storage="memmap", memmap_dir=str(tmp_path / "mm"))
    Trainer(cfg, cell()).run()
    assert os.path.getsize(tmp_path / "mm" / "replay_color.u8") >= 16 * SIZE * SIZE * 3
    cfg.trainer.resume, cfg.trainer.iterations = True, 5
    t = Trainer(cfg, cell())
    assert len(t.replay) == 3
    t.run()
    assert len(t.replay) == 5


def test_double_dqn_labels_use_the_target_net_at_the_online_argmax(tmp_path):
    """future_value=double: y = r + gamma Q_target(s', argmax_a Q_online(s', a)), with one full
    network pass per iteration (the maps of s' serve the next selection), and replayed labels
    evaluated at the stored argmax."""
    cfg = config(tmp_path, iterations=8, checkpoint_every=100)
    cfg.agent.future_value = "double"
    cfg.agent.target_sync_every = 5
    t = Trainer(cfg, cell())
    agent = t.agent
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():  # online far from target, so the two future terms differ
        for p in agent.online.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    passes = []
    orig_maps = agent.q_maps
    agent.q_maps = lambda *a, **k: passes.append(1) or orig_maps(*a, **k)
    orig_learn = agent.learn
    gaps, vs_max = [], []

    def learn(color, height, primitive, rotation, row, col, labels, weights=None):
        b = t.replay.get([t.replay.newest])
        if not b.done[0]:  # the new transition's label, recomputed by hand before the update
            online = orig_maps(b.next_color[0], b.next_height[0])
            target = orig_maps(b.next_color[0], b.next_height[0], network="target")
            code, r, i, j = b.next_action[0]
            name = ("push", "grasp")[code]
            # the stored action is the online argmax (s' is stored at 0.1 mm: up to that)
            best = max(float(m.max()) for m in online.values())
            assert best - float(online[name][r, i, j]) < 2e-3
            q = float(target[name][r, i, j])
            gaps.append(abs(labels[0] - (b.reward[0] + cfg.agent.gamma * q)))
            q_max = max(float(m.max()) for m in target.values())
            vs_max.append(abs(labels[0] - (b.reward[0] + cfg.agent.gamma * q_max)))
        return orig_learn(color, height, primitive, rotation, row, col, labels, weights)

    agent.learn = learn
    t.run()
    resets = len({r["scene"] for r in read_log(t.log_path)})
    assert len(passes) <= 8 + resets  # one pass per iteration, plus one per fresh scene
    assert gaps and max(gaps) < 2e-3  # replay keeps s' at 0.1 mm: within quantisation
    assert max(vs_max) > 1e-2  # and it is not eq. 34's max over the target maps
    b = t.replay.get(np.arange(len(t.replay)))  # replayed labels under the current target net
    cur = (b.label_version == agent.target_version) & ~b.done & (b.next_action[:, 0] >= 0)
    fresh = agent.target_values_at(b.next_color, b.next_height, b.next_action)
    np.testing.assert_allclose(b.label[cur], (b.reward + cfg.agent.gamma * fresh)[cur], atol=2e-3)


def test_target_values_at_equal_the_target_maps_at_those_actions():
    agent = Agent(tiny_model(), AgentConfig(), heightmap_size=SIZE, seed=3)
    for net in (agent.online.push, agent.online.grasp):  # online != target: the choice matters
        net.head[-1].bias.data += 0.5
    rng = np.random.default_rng(0)
    colors = rng.integers(0, 255, (2, SIZE, SIZE, 3), dtype=np.uint8)
    heights = (rng.random((2, SIZE, SIZE)) * 0.05).astype(np.float32)
    actions = np.array([[0, 5, 10, 20], [1, 33, 60, 3]])
    got = agent.target_values_at(colors, heights, actions)
    for i, (p, r, row, col) in enumerate(actions):
        maps = agent.q_maps(colors[i], heights[i], network="target")
        assert got[i] == pytest.approx(float(maps[("push", "grasp")[p]][r, row, col]), abs=1e-5)
        online = agent.q_maps(colors[i], heights[i])
        assert abs(float(online[("push", "grasp")[p]][r, row, col]) - got[i]) > 1e-3


def test_no_change_future_zero_labels_failures_that_changed_nothing_zero(tmp_path):
    """With VPG's rule every action of a scene where nothing ever changes is labelled 0 and
    stored without a future term; with eq. 34 its label is gamma * max Q_target(s')."""
    for rule in ("zero", "bootstrap"):
        cfg = config(tmp_path / rule, iterations=4)
        cfg.agent.no_change_future = rule
        t = Trainer(cfg, StillWorkcell(size=SIZE, n_objects=2, seed=0, block_half=4))
        log = read_log(t.run().log_path)
        labels = [r["label"] for r in log if r["reset_reason"] is None]
        b = t.replay.get(np.arange(len(t.replay)))
        if rule == "zero":
            assert labels and all(v == 0.0 for v in labels) and b.done.all()
        else:
            assert labels and all(v != 0.0 for v in labels) and not b.done[:len(labels)].all()


def test_bootstrap_on_reset_bootstraps_and_the_next_selection_sees_the_new_scene(tmp_path):
    """bootstrap_on_reset=true: the action before a reset is labelled r + gamma Q(s') (it was
    r alone whatever the setting), and the maps of that s' never serve the next scene."""
    cfg = config(tmp_path, iterations=3)
    cfg.agent.future_value = "double"
    cfg.agent.bootstrap_on_reset = True
    cfg.trainer.no_change_reset = 1  # every action of the still scene resets it
    t = Trainer(cfg, StillWorkcell(size=SIZE, n_objects=2, seed=0, block_half=4))
    seen = []
    orig = t.agent.select
    t.agent.select = lambda *a, maps=None, **k: seen.append(maps) or orig(*a, maps=maps, **k)
    log = read_log(t.run().log_path)
    assert all(r["reset_reason"] is not None for r in log)
    assert all(r["label"] != 0.0 for r in log)  # reward 0, so only the future term
    assert seen[1:] == [None, None]


class EvenColumnsWorkcell(SyntheticWorkcell):
    """A workcell whose landing check accepts grasps on even columns only."""

    def landing_check(self, height, num_rotations=36):
        self.checked = getattr(self, "checked", 0) + 1
        return lambda rotation, row, col: col % 2 == 0


def test_trainer_wires_the_landing_check_into_selection_and_the_labels_argmax(tmp_path):
    """primitives.grasp_landing (a workcell with ``landing_check``): every greedy grasp, and
    every double-DQN label's stored argmax grasp, is one the check accepts."""
    cfg = config(tmp_path, iterations=10, checkpoint_every=100)
    cfg.agent.future_value = "double"
    cfg.agent.epsilon_start = cfg.agent.epsilon_end = 0.0  # greedy throughout
    cfg.ablation.grasp_only = True  # every action a grasp
    wc = EvenColumnsWorkcell(size=SIZE, n_objects=3, seed=0, block_half=4, push_pixels=8)
    t = Trainer(cfg, wc)
    (landing,) = t.agent.rules  # learning.selection.landing.LandingCheck
    assert landing.source == wc.landing_check and landing.num_rotations == 36
    t.run()
    rows = read_log(t.log_path)
    grasps = [r for r in rows if r["primitive"] == "grasp" and not r["explored"]]
    assert grasps and all(r["col"] % 2 == 0 for r in grasps)
    b = t.replay.get(np.arange(len(t.replay)))
    stored = b.next_action[(b.next_action[:, 0] == 1)]
    assert len(stored) and (stored[:, 3] % 2 == 0).all()
    assert wc.checked >= 2 * len(rows) - 2  # selection and label, per iteration


def test_the_next_selection_takes_the_bootstrap_argmax_and_chooses_the_same(tmp_path):
    """future_value=double: the label's argmax on s' is the next greedy action, so the next
    selection takes it (Agent.action_at) instead of searching the same maps again: one landing
    search per iteration instead of two, and the same run, action for action and weight for
    weight, as one that searches again."""
    class CountingWorkcell(EvenColumnsWorkcell):
        candidates = 0

        def landing_check(self, height, num_rotations=36):
            accepts = super().landing_check(height, num_rotations)

            def check(rotation, row, col):
                self.candidates += 1
                return accepts(rotation, row, col)

            return check

    def run(run_dir, reuse):
        cfg = config(run_dir, iterations=12, checkpoint_every=100)
        cfg.agent.future_value = "double"
        wc = CountingWorkcell(size=SIZE, n_objects=3, seed=0, block_half=4, push_pixels=8)
        t = Trainer(cfg, wc)
        if not reuse:
            t.agent.action_at = lambda code, maps: None  # select searches its maps again
        t.run()
        rows = [{k: v for k, v in r.items() if not k.startswith("seconds")}
                for r in read_log(t.log_path)]
        return rows, wc.candidates, t.agent.online.state_dict()

    rows, checks, weights = run(tmp_path / "reuse", True)
    rows_again, checks_again, weights_again = run(tmp_path / "again", False)
    assert rows == rows_again and len(rows) == 12
    assert any(not r["explored"] for r in rows) and any(r["explored"] for r in rows)
    assert all(torch.equal(weights[k], weights_again[k]) for k in weights)
    greedy_after_bootstrap = sum(not r["explored"] for r in rows[1:])
    assert checks_again - checks >= greedy_after_bootstrap > 0





class LosingWorkcell(SyntheticWorkcell):
    """Every action executes and grasps nothing; while ``lose`` is set it moves an object out
    of the workspace."""

    lose = True

    def execute(self, action, heightmaps):
        from pushgrasp.workcell import Outcome

        self.out = self.lose
        return Outcome(action, (0.0, 0.0, 0.0), 0.0, True, False, 0.01, None)


def test_lost_object_reward_replaces_the_reward_only_of_an_action_that_lost_an_object():
    """The paper (null) pays a push that changed the scene 0.5 even when it pushed an object
    out, and a failed grasp 0 either way; lost_object_reward=-0.5 pays both -0.5 when they lost
    an object, and leaves every other action as eqs 42-45 pay it."""
    from pushgrasp.learning.trainer import act
    from pushgrasp.workcell import RESET_OUT, Action

    wc = LosingWorkcell(size=SIZE, n_objects=2, seed=0, block_half=4)
    state = wc.observe()
    push, grasp = Action("push", 0, 10, 10, 0.0), Action("grasp", 0, 10, 10, 0.0)
    changed = lambda *a: True  # noqa: E731  (the change detector sees a change)
    paper, costly = config("unused"), config("unused")
    costly.agent.lost_object_reward = -0.5
    for cfg, action, want in ((paper, push, 0.5), (paper, grasp, 0.0), (costly, push, -0.5),
                              (costly, grasp, -0.5)):
        acted = act(wc, action, state, changed, None, cfg, 0)
        assert (acted.reset_reason, acted.changed, acted.reward) == (RESET_OUT, True, want)
    wc.lose = False
    for action, want in ((push, 0.5), (grasp, 0.0)):
        acted = act(wc, action, state, changed, None, costly, 0)
        assert (acted.reset_reason, acted.reward) == (None, want)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "zero"])
def test_lost_object_reward_must_be_null_or_a_finite_number(bad):
    with pytest.raises(ValueError, match="agent.lost_object_reward"):
        AgentConfig(lost_object_reward=bad).validate()
