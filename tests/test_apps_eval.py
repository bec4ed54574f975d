"""The evaluation loop applies the clearance rule over a workcell; checkpoint config lookup."""

from types import SimpleNamespace

import numpy as np

from pushgrasp.apps.eval import Decision, find_run_config, run_episode
from pushgrasp.workcell import Action, Outcome


class ScriptedCell:
    """A workcell whose grasps succeed per a script; objects leave when grasped."""

    def __init__(self, n, grasp_script):
        self.n = n
        self.script = list(grasp_script)
        self.observed = 0

    def objects_left(self):
        return self.n

    def observe(self):
        self.observed += 1
        return SimpleNamespace(height=np.full((4, 4), self.n, np.float32),
                               color=np.zeros((4, 4, 3), np.uint8))

    def execute(self, action, hm):
        ok = action.primitive == "grasp" and self.script.pop(0)
        self.n -= ok
        return Outcome(action, (0.0, 0.0, 0.0), 0.0, True, ok, 0.01, None)

    def needs_reset(self):
        return "empty workspace" if self.n == 0 else None


def grasp_policy(hm):
    return Decision(Action("grasp", 0, 1, 1, 0.5), None, None)


def no_change(prev, cur, executed):
    return False


def test_episode_clears():
    cell = ScriptedCell(2, [False, True, False, True])
    rows, n = run_episode(cell, grasp_policy, no_change, 0, 10, 100)
    assert n == 2 and len(rows) == 4
    assert rows[-1]["objects_left"] == 0 and rows[-1]["reset"] == "empty workspace"
    assert [r["grasp_success"] for r in rows] == [False, True, False, True]
    assert rows[1]["change_detected"]  # a successful grasp is a change (eq. 45 text)


def test_episode_ends_after_more_than_ten_failures():
    cell = ScriptedCell(3, [False] * 50)
    rows, _ = run_episode(cell, grasp_policy, no_change, 0, 10, 100)
    assert len(rows) == 11
    rows, _ = run_episode(ScriptedCell(3, [False] * 50), grasp_policy, no_change, 0, 10, 5)
    assert len(rows) == 5  # the action cap


def test_find_run_config(tmp_path):
    (tmp_path / "config.yaml").write_text("model: {name: light}\n")
    (tmp_path / "checkpoints").mkdir()
    ckpt = tmp_path / "checkpoints" / "last.pt"
    ckpt.write_bytes(b"")
    assert find_run_config(str(ckpt)) == str(tmp_path / "config.yaml")
    assert find_run_config(str(tmp_path)) == str(tmp_path / "config.yaml")


def test_testcase_jitter_is_small_seeded_and_optional():
    from pushgrasp.apps.eval import jittered
    from pushgrasp.hal.sim.testcases import load_testcase

    case = load_testcase("challenging/00")
    a = jittered(case, np.random.default_rng([0, 1]), 0.001, 0.0175)
    b = jittered(case, np.random.default_rng([0, 1]), 0.001, 0.0175)
    c = jittered(case, np.random.default_rng([0, 2]), 0.001, 0.0175)
    assert a == b and a != c
    for s0, s1 in zip(case, a, strict=True):
        d = np.subtract(s1.position, s0.position)
        assert np.all(np.abs(d[:2]) <= 0.001) and d[2] == 0.0 and np.abs(d[:2]).max() > 0
        e = np.subtract(s1.euler, s0.euler)
        assert e[0] == e[1] == 0.0 and 0 < abs(e[2]) <= 0.0175
        assert s1.shape == s0.shape and s1.color == s0.color
    assert jittered(case, np.random.default_rng(0), 0.0, 0.0) == case


class PushOutCell(ScriptedCell):
    """The first push shoves one object out of the workspace; the grasps then clear the rest."""

    def __init__(self, n):
        super().__init__(n, [True] * n)
        self.out = 0
        self.actions = 0

    def execute(self, action, hm):
        self.actions += 1
        if self.actions == 1:
            self.n -= 1
            self.out += 1
            return Outcome(action, (0.0, 0.0, 0.0), 0.0, True, False, 0.01, None)
        return super().execute(action, hm)

    def objects_pushed_out(self):
        return self.out

    def needs_reset(self):
        return "object out of workspace" if self.out else super().needs_reset()


def test_pushed_out_object_does_not_end_the_run_but_costs_completion():
    from pushgrasp.learning.metrics import END_LOST, Step, summarize_run

    cell = PushOutCell(3)
    policy_calls = []

    def policy(hm):
        policy_calls.append(1)
        prim = "push" if len(policy_calls) == 1 else "grasp"
        return Decision(Action(prim, 0, 1, 1, 0.5), None, None)

    rows, n = run_episode(cell, policy, lambda p, c, e: e, 0, 10, 100)
    assert n == 3 and len(rows) == 3  # the push, then two grasps clear what is inside
    assert [r["pushed_out"] for r in rows] == [1, 1, 1]
    res = summarize_run([Step.from_row(r) for r in rows], n)
    assert res.ended_by == END_LOST and not res.completed
    assert (res.objects_removed, res.pushed_out) == (2, 1)


class LearningPolicy:
    """Grasps at (1, 1) and records what run_episode hands to ``learn``."""

    def __init__(self):
        self.learned, self.lost = [], []

    def __call__(self, hm):
        return Decision(Action("grasp", 0, 1, 1, 0.5), None, None)

    def learn(self, hm, action, executed, grasp_success, change_detected, hm_next,
              object_lost=False):
        self.learned.append((float(hm.height[0, 0]), action.primitive, executed, grasp_success,
                             change_detected, float(hm_next.height[0, 0])))
        self.lost.append(object_lost)


def test_online_learning_sees_every_action_but_the_last_with_its_outcome():
    """VPG's test protocol: a step on each executed action while the run goes on; the action
    that ends the run teaches nothing (the weights are restored before the next run)."""
    policy = LearningPolicy()
    rows, _ = run_episode(ScriptedCell(2, [False, True, True]), policy, no_change, 0, 10, 100)
    assert len(rows) == 3
    # (objects before, primitive, executed, success, change, objects after) per action
    assert policy.learned == [(2.0, "grasp", True, False, False, 2.0),
                              (2.0, "grasp", True, True, True, 1.0)]
    assert policy.lost == [False, False]  # a cell that pushed nothing out


def test_online_learning_is_told_which_action_moved_an_object_out():
    """The push that moves an object out is handed to ``learn`` with object_lost=True, the
    grasps after it (the count stays 1) with False."""
    class PushingLearner(LearningPolicy):
        def __call__(self, hm):
            prim = "push" if not self.learned else "grasp"
            return Decision(Action(prim, 0, 1, 1, 0.5), None, None)

    policy = PushingLearner()
    rows, _ = run_episode(PushOutCell(3), policy, lambda p, c, e: e, 0, 10, 100)
    assert [r["pushed_out"] for r in rows] == [1, 1, 1]
    assert policy.lost == [True, False]  # the last action ends the run and teaches nothing


def _online_policy(lr=0.002, **agent_cfg):
    from pushgrasp.apps.policy import OnlineLearningPolicy
    from pushgrasp.learning.agent import Agent
    from pushgrasp.learning.config import AgentConfig, ModelConfig

    model = ModelConfig(name="tiny", trunk="light", trunk_scale=0.5, trunk_stride=4,
                        light_channels=[8, 8, 8], head_channels=8, device="cpu",
                        precision="fp32")
    agent = Agent(model, AgentConfig(future_value="double", lr_decay_at=[1], **agent_cfg),
                  heightmap_size=64, seed=0)
    return OnlineLearningPolicy(agent, lr)


def test_online_policy_learns_a_failed_grasp_down_and_restores_the_trained_weights():
    """The label is eq. 34 with the trained net as target at the online argmax of s' (hand
    computed from the frozen copy); the step lowers Q at the failed grasp towards it; reset()
    restores the trained weights bit for bit, a fresh optimiser and the online rate."""
    import copy

    import torch

    from pushgrasp.learning.synthetic import SyntheticWorkcell

    policy = _online_policy()
    agent = policy.agent
    trained = copy.deepcopy(agent.online)
    hm = SyntheticWorkcell(size=64, n_objects=3, seed=0, block_half=4).observe()
    d = policy(hm)
    a = d.action
    q_before = float(agent.q_maps(hm.color, hm.height)["grasp"][a.rotation, a.row, a.col])
    maps = {p: m for p, m in agent.q_maps(hm.color, hm.height).items()}
    best = agent.argmax(maps, hm.height)
    with torch.no_grad():  # the oracle: the frozen trained net at the online argmax of s' = s
        x = agent.inputs(hm.color, hm.height)
        v = float(trained.net(best.primitive).q_at(x, torch.tensor([best.rotation]),
                                                   torch.tensor([best.row]),
                                                   torch.tensor([best.col]))[0])
    fail = Action("grasp", a.rotation, a.row, a.col, a.q_value)
    label = policy.learn(hm, fail, True, False, False, hm)
    assert abs(label - 0.5 * v) < 1e-5  # r = 0, gamma = 0.5
    q_after = float(agent.q_maps(hm.color, hm.height)["grasp"][a.rotation, a.row, a.col])
    assert q_before > label and label < q_after < q_before  # moved towards the label
    assert agent.optimizer.param_groups[0]["lr"] == 0.002  # the online rate, no decay schedule
    assert agent.optimizer.state  # momentum buffers exist after a step
    policy.reset()
    for k, t in trained.state_dict().items():
        assert torch.equal(agent.online.state_dict()[k], t), k
        assert torch.equal(agent.target.state_dict()[k], t), k
    assert not agent.optimizer.state and agent.updates == 0
    assert policy(hm).action == d.action  # the same first choice in every run


def test_online_learning_prices_a_lost_object_as_training_does():
    """With agent.lost_object_reward=-0.5 a failed grasp that moved an object out is labelled
    -0.5 + gamma * v instead of gamma * v (two policies built alike, so v is the same); with
    the paper's null the flag changes nothing."""
    from pushgrasp.learning.synthetic import SyntheticWorkcell

    hm = SyntheticWorkcell(size=64, n_objects=3, seed=0, block_half=4).observe()

    def label(object_lost, **agent_cfg):
        policy = _online_policy(**agent_cfg)
        a = policy(hm).action
        return policy.learn(hm, Action("grasp", a.rotation, a.row, a.col, a.q_value), True,
                            False, False, hm, object_lost=object_lost)

    plain = label(False, lost_object_reward=-0.5)
    assert abs(label(True, lost_object_reward=-0.5) - (plain - 0.5)) < 1e-5
    assert abs(label(True) - plain) < 1e-5


def test_evaluation_sets_the_edge_first_rule_over_the_checkpoints_and_checks_it():
    """pushgrasp-eval edge_first_pixels=N / edge_first_bonus=B replace the checkpoint's agent
    settings (null keeps them); a bad value is refused naming the key as given."""
    import pytest

    from pushgrasp.apps.config import EvalAppConfig
    from pushgrasp.apps.policy import with_selection_rule
    from pushgrasp.learning.config import AgentConfig

    saved = AgentConfig(action_mask="objects", edge_first_pixels=4)
    keep = with_selection_rule(saved, EvalAppConfig(edge_first_pixels=None, edge_first_bonus=None))
    assert keep is saved
    new = with_selection_rule(saved, EvalAppConfig(edge_first_pixels=15, edge_first_bonus=0.3))
    assert (new.edge_first_pixels, new.edge_first_bonus, new.action_mask) == (15, 0.3, "objects")
    assert saved.edge_first_pixels == 4  # the loaded config itself is left alone
    with pytest.raises(ValueError, match="edge_first_bonus.*given to the evaluation"):
        with_selection_rule(saved, EvalAppConfig(edge_first_bonus=-1.0))
    skip = with_selection_rule(saved, EvalAppConfig(no_change_skip_pixels=2))
    assert (skip.no_change_skip_pixels, skip.edge_first_pixels) == (2, 4)
    with pytest.raises(ValueError, match="no_change_skip_pixels.*given to the evaluation"):
        with_selection_rule(saved, EvalAppConfig(no_change_skip_pixels=-2))


def test_online_policy_tells_the_selection_rules_how_an_action_went_and_forgets_at_each_run():
    """The policy reports each action to the agent (Agent.note_outcome, which run_episode calls
    before learning): a failed grasp edge_first chose is remembered, a success or a new run
    clears the memory; an action that failed and changed nothing is remembered by
    no_change_skip until a change."""
    from pushgrasp.learning.synthetic import SyntheticWorkcell

    hm = SyntheticWorkcell(size=64, n_objects=3, seed=0, block_half=4).observe()
    policy = _online_policy(edge_first_pixels=3, no_change_skip_pixels=2)
    no_repeat, edge = policy.agent.rules
    a = policy(hm).action
    edge.chosen = a  # as if the rule had chosen it over the greedy grasp
    policy.note_outcome(a, True, False, False)
    assert edge.skip == [(a.row, a.col)]
    assert no_repeat.failed == [(a.primitive, a.rotation, a.row, a.col)]
    b = policy(hm).action
    assert (b.primitive, b.rotation, b.row, b.col) != (a.primitive, a.rotation, a.row, a.col)
    policy.reset()
    assert edge.skip == [] and no_repeat.failed == []
    edge.skip = [(1, 1)]
    policy.note_outcome(a, True, True, True)
    assert edge.skip == []


def test_frozen_policy_tells_the_selection_rules_and_forgets_at_each_run():
    """learn_online=false: the frozen GreedyPolicy reports outcomes to the agent as the online
    one does, and reset() (each run's start) clears the memory, so a failure of one run does not
    steer the next run's scene."""
    from pushgrasp.apps.policy import GreedyPolicy
    from pushgrasp.learning.synthetic import SyntheticWorkcell

    hm = SyntheticWorkcell(size=64, n_objects=3, seed=0, block_half=4).observe()
    policy = GreedyPolicy(_online_policy(no_change_skip_pixels=2).agent)
    (no_repeat,) = policy.agent.rules
    a = policy(hm).action
    policy.note_outcome(a, True, False, False)
    assert no_repeat.failed == [(a.primitive, a.rotation, a.row, a.col)]
    b = policy(hm).action
    assert (b.primitive, b.rotation, b.row, b.col) != (a.primitive, a.rotation, a.row, a.col)
    policy.reset()
    assert no_repeat.failed == []
    c = policy(hm).action
    assert (c.primitive, c.rotation, c.row, c.col) == (a.primitive, a.rotation, a.row, a.col)


def test_run_episode_reports_each_action_to_the_policy_before_it_learns():
    """run_episode calls the policy's note_outcome with (action, executed, grasp success, change
    detected) after every action the run goes on from, before learn, for a frozen policy too."""
    from pushgrasp.apps.eval import run_episode
    from pushgrasp.apps.policy import Decision
    from pushgrasp.learning.synthetic import SyntheticWorkcell
    from pushgrasp.workcell import Action

    cell = SyntheticWorkcell(size=64, n_objects=3, seed=0, block_half=4)
    calls = []

    class Repeats:  # a frozen policy that always grasps the bare corner (fails, no change)
        def __call__(self, hm):
            return Decision(Action("grasp", 0, 1, 1, 0.0), None, None)

        def note_outcome(self, action, executed, grasp_success, changed):
            calls.append(("note", action.row, executed, grasp_success, changed))

        def learn(self, *args, **kwargs):
            calls.append(("learn",))

    rows, _ = run_episode(cell, Repeats(), lambda a, b, e: False, 3, max_failures=2,
                          max_actions=10)
    assert len(rows) == 3  # the third consecutive failure ends the run
    assert calls == [("note", 1, rows[0]["executed"], False, False), ("learn",)] * 2


def _jaw_yaws(monkeypatch):
    """Record, per executed action, its rotation index and the yaw (deg, mod 180) of the line
    from the left to the right RG2 finger in the simulation each time the gripper closes: the
    jaw's executed closing direction, read from MuJoCo's bodies (not from the workcell's maths)."""
    import math

    from pushgrasp.hal.sim.devices import SimGripper
    from pushgrasp.hal.sim.model import FINGER_BODIES
    from pushgrasp.workcell import Workcell

    closes, executed = [], []
    real_close, real_execute = SimGripper.close, Workcell.execute

    def close(self, force=None):
        w = self._world
        w.sync()
        left, right = (w.data.xpos[w.model.body(name).id] for name in FINGER_BODIES)
        closes.append(math.degrees(math.atan2(right[1] - left[1], right[0] - left[0])) % 180)
        return real_close(self, force)

    def execute(self, action, heightmaps):
        del closes[:]
        out = real_execute(self, action, heightmaps)
        if action.primitive == "grasp" and out.executed and closes:
            executed.append((action.rotation, action.num_rotations, list(closes)))
        return out

    monkeypatch.setattr(SimGripper, "close", close)
    monkeypatch.setattr(Workcell, "execute", execute)
    return executed


def test_a_16_rotation_model_grasps_at_r_times_22_5_degrees_in_training_and_evaluation(
        tmp_path, monkeypatch):
    """model.num_rotations=16 (VPG's count): the jaw of rotation r closes along r x 22.5 degrees
    (mod 180, a parallel jaw), in training and in the evaluation of the trained checkpoint."""
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import CONFIG_MODULE, register
    from pushgrasp.apps.eval import run_eval
    from pushgrasp.apps.train import run_train

    register()
    grasps = _jaw_yaws(monkeypatch)
    model = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
             "model.trunk_stride=8", "model.device=cpu", "model.num_rotations=16"]
    train_dir, eval_dir = str(tmp_path / "train"), str(tmp_path / "eval")
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        # every action a grasp at a random rotation, pixel and (so most grasps close) place
        run_train(compose("train", overrides=[
            *model, "ablation=grasp_only", "agent.exploration=uniform", "agent.epsilon_start=1",
            "agent.epsilon_end=1", "iterations=6", f"run_dir={train_dir}", "progress=false",
            "replay.capacity=16"]))
        trained = list(grasps)
        del grasps[:]
        run_eval(compose("eval", overrides=[
            f"checkpoint={train_dir}", "scenarios=[challenging/00]", "runs=1", "max_actions=3",
            "qmap_pngs=0", "learn_online=false", f"output_dir={eval_dir}", "progress=false"]),
            eval_dir)
    for name, seen in (("training", trained), ("evaluation", grasps)):
        assert seen, f"no executed grasp closed the gripper in {name}"
        for rotation, k, yaws in seen:
            assert k == 16
            want = rotation * 22.5 % 180
            for yaw in yaws:  # the jaw line: theta or theta + 180 degrees
                assert min(abs(yaw - want), 180 - abs(yaw - want)) < 1.0, (name, rotation, yaw)
    assert any(r % 8 for r, _, _ in trained)  # a rotation whose 10-degree reading differs


def test_run_episode_gives_the_agent_the_factorys_rules_over_this_workcell():
    """Each run builds the agent's selection rules by learning.selection.selection_rules from
    the agent's config (as the evaluation set it) and the workcell's landing check."""
    from pushgrasp.learning.config import AgentConfig, ModelConfig
    from pushgrasp.learning.selection.landing import LandingCheck
    from pushgrasp.learning.selection.no_repeat import NoRepeat

    class LandingCell(ScriptedCell):
        def landing_check(self, height, num_rotations=36):
            return None

    class Policy:
        def __init__(self):
            self.rules = []
            self.agent = SimpleNamespace(
                cfg=AgentConfig(no_change_skip_pixels=2), model_cfg=ModelConfig(num_rotations=16),
                set_view=lambda size, margin: None, set_rules=self.rules.append)

        def __call__(self, hm):
            return grasp_policy(hm)

    policy, cell = Policy(), LandingCell(1, [True])
    run_episode(cell, policy, no_change, 0, 10, 5)
    (rules,) = policy.rules
    assert [type(r) for r in rules] == [LandingCheck, NoRepeat]
    assert rules[0].source == cell.landing_check and rules[0].num_rotations == 16


def test_evaluating_the_shipped_policy_with_another_rotation_count_is_refused(tmp_path):
    """pushgrasp-eval model_from_checkpoint=false model.num_rotations=16: the shipped policy
    (36 rotations) is refused before any run, in one line naming both counts."""
    import pytest
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import CONFIG_MODULE, register
    from pushgrasp.apps.eval import run_eval
    from pushgrasp.learning.checkpoint import CheckpointError

    register()
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        cfg = compose("eval", overrides=[
            "model=compact", "model.num_rotations=16", "model_from_checkpoint=false",
            "scenarios=[challenging/00]", "runs=1", "progress=false",
            f"output_dir={tmp_path}"])
        with pytest.raises(CheckpointError) as err:
            run_eval(cfg, str(tmp_path))
    msg = str(err.value)
    assert "\n" not in msg and "num_rotations=36, not 16" in msg
    assert not (tmp_path / "episodes.jsonl").exists()
