"""The shipped policy: weights only, its checksum, rebuilt from its own config, the regression
guard (it grasps an isolated cube in the simulation) and the eval app's default."""

from __future__ import annotations

import json
import os

import pytest
import torch
from hydra import compose, initialize_config_module

from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import run_eval
from pushgrasp.learning.agent import Agent
from pushgrasp.learning.config import AblationConfig, AgentConfig, ModelConfig
from pushgrasp.learning.networks import PushGraspNet
from pushgrasp.learning.policy_file import (
    FORMAT,
    sha256,
    shipped_policies,
    shipped_policy_path,
    sidecar,
)

register()


@pytest.mark.parametrize("name", ["compact_seed0", "compact_seed0_border"])
def test_shipped_policy_is_weights_only_with_its_config_and_checksum(name):
    path = shipped_policies()[name]
    assert os.path.isfile(path), f"no shipped policy at {path}"
    assert os.path.getsize(path) < 2_000_000  # small: weights only, no replay or optimiser
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == FORMAT and raw["iterations"] > 0
    with open(sidecar(path)) as f:
        meta = json.load(f)
    assert meta["sha256"] == sha256(path)
    assert meta["iterations"] == raw["iterations"] and meta["config"] == raw["config"]
    assert meta["provenance"]["command"].startswith("pushgrasp-train")
    # the network is rebuilt from the saved config alone and takes every saved tensor
    model = ModelConfig(**raw["config"]["model"])
    AgentConfig(**raw["config"]["agent"]).validate()
    AblationConfig(**raw["config"]["ablation"]).validate()
    net = PushGraspNet(model, raw["heightmap_size"])
    assert set(net.state_dict()) == set(raw["online"])
    net.load_state_dict(raw["online"])
    agent = Agent.from_checkpoint(path)
    assert agent.model_cfg == model


@pytest.mark.parametrize("name,margin", [(None, 12), ("compact_seed0_border", 0),
                                         ("compact_seed0_border", 12)])
def test_eval_without_checkpoint_uses_the_shipped_policy_and_grasps_an_isolated_cube(tmp_path,
                                                                                     name, margin):
    """The regression guard, for the default policy (no checkpoint given, the default preset's
    12-pixel view margin) and, by name, the
    fine-tuned one with the options it is evaluated with; with a view margin, on heightmaps
    2.4 cm wider on every side, every action stays inside the workspace."""
    case = tmp_path / "one_cube.txt"
    case.write_text("cube 0.9 0.3 0.2 -0.50 0.02 0.025 0 0 0.4\n")
    out = str(tmp_path / "eval")
    chosen = ([] if name is None else
              [f"checkpoint={name}", "primitives=landing_soft", "edge_first_pixels=10",
               f"workcell.view_margin_pixels={margin}"])
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        cfg = compose("eval", overrides=[
            "scenario=file", f"scenario.testcase={case}", "runs=2", "max_actions=3",
            "qmap_pngs=0", f"output_dir={out}", "progress=false", *chosen])
        paths = run_eval(cfg, out)
    report = json.load(open(paths["json"]))
    expected = shipped_policy_path() if name is None else shipped_policies()[name]
    assert report["meta"]["checkpoint"] == os.path.abspath(expected)
    assert report["meta"]["model"] == "compact"  # the policy's own preset, not eval.yaml's
    rows = [json.loads(line) for line in open(paths["episodes"])]
    for run in {r["run"] for r in rows}:
        steps = sorted((r for r in rows if r["run"] == run), key=lambda r: r["step"])
        assert steps[-1]["objects_left"] == 0, steps  # cleared within 3 actions
        assert any(r["primitive"] == "grasp" and r["grasp_success"] for r in steps)
    assert all(margin <= r[k] < 224 + margin for r in rows for k in ("row", "col"))
    grasp = next(r for r in rows if r["grasp_success"])
    assert grasp["position"][:2] == pytest.approx([-0.50, 0.02], abs=0.02)  # on the cube
    if margin:
        assert report["meta"]["settings_changed"]["workcell.view_margin_pixels"] == margin


def test_shipped_policy_records_its_training_primitives_so_eval_names_changes():
    """The sidecar holds the whole ``primitives`` of the shipped run's config (the paper's, 40 N,
    fully open, best Q), so evaluating it with ``primitives=landing_soft`` names the three keys
    that preset changes, and the defaults change nothing."""
    import yaml
    from omegaconf import OmegaConf

    from pushgrasp.apps.eval import primitives_unlike_training, training_primitives

    path = shipped_policy_path()
    trained = training_primitives(path)
    run = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "train_logs",
                       "shipped_recipe_seed0.config.yaml")
    with open(run) as f:
        recorded = yaml.safe_load(f)["primitives"]
    assert {k: trained[k] for k in recorded} == recorded  # copied from the run, nothing lost
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        default = OmegaConf.to_container(compose("eval", overrides=["preset=paper"])
                                          .primitives, resolve=True)
        soft = OmegaConf.to_container(compose("eval", overrides=["primitives=landing_soft"])
                                      .primitives, resolve=True)
    assert primitives_unlike_training(path, default) == {}
    assert primitives_unlike_training(path, soft) == {
        "grasp_force": [40.0, 10.0], "grasp_opening": ["full", "fit"],
        "grasp_landing": ["any", "enclosing"]}


def test_eval_takes_a_shipped_policy_by_name_and_a_bad_name_lists_them(tmp_path):
    """``checkpoint=compact_seed0`` (or with ``.pt``) is the packaged file, wherever the
    evaluation runs from; a path that exists is kept as given; an unknown name is refused with
    the shipped names."""
    from pushgrasp.apps.config import EvalAppConfig
    from pushgrasp.apps.eval import with_shipped_policy
    from pushgrasp.apps.policy import checkpoint_file

    shipped = shipped_policies()
    assert shipped["compact_seed0"] == shipped_policy_path()
    for given in ("compact_seed0", "compact_seed0.pt"):
        cfg = with_shipped_policy(EvalAppConfig(checkpoint=given))
        assert cfg.checkpoint == shipped_policy_path()
    local = tmp_path / "compact_seed0.pt"  # a user's own file of that name wins
    local.write_bytes(b"x")
    kept = with_shipped_policy(EvalAppConfig(checkpoint=str(local)))
    assert kept.checkpoint == str(local)
    cfg = with_shipped_policy(EvalAppConfig(checkpoint="no_such_policy"))
    with pytest.raises(FileNotFoundError, match="name of a shipped policy .*compact_seed0"):
        checkpoint_file(str(cfg.checkpoint))


def test_a_fine_tuned_policy_report_counts_the_iterations_it_started_from(tmp_path):
    """The report of ``compact_seed0_border`` says it was fine-tuned from the shipped weights
    after their 3,000 iterations, 4,000 in all (its file alone says 1,000); a fine-tuned run's
    checkpoint says so from its ``config.yaml``; a policy from random weights says nothing."""
    from omegaconf import OmegaConf

    from pushgrasp.apps.eval import checkpoint_iterations, fine_tuned_from
    from pushgrasp.apps.report import markdown_report

    border = shipped_policies()["compact_seed0_border"]
    ft = fine_tuned_from(border)
    assert ft == {"init_weights": "pushgrasp/models/compact_seed0.pt", "init_iterations": 3000}
    text = markdown_report({}, {"training_iterations": checkpoint_iterations(border),
                                "fine_tuned_from": ft})
    assert ("- trained for: 1,000 training iterations, fine-tuned from "
            "`pushgrasp/models/compact_seed0.pt` after its 3,000 (4,000 in all)") in text
    assert fine_tuned_from(shipped_policy_path()) is None
    plain = markdown_report({}, {"training_iterations": 3000, "fine_tuned_from": None})
    assert "- trained for: 3,000 training iterations\n" in plain
    run = tmp_path / "run"  # a training run's checkpoint: the init is read from its config
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"")
    OmegaConf.save(OmegaConf.create({"trainer": {"init_weights": "compact_seed0"}}),
                   run / "config.yaml")
    assert fine_tuned_from(str(run / "checkpoint.pt")) == {"init_weights": "compact_seed0",
                                                           "init_iterations": 3000}
    OmegaConf.save(OmegaConf.create({"trainer": {"init_weights": str(tmp_path / "gone.pt")}}),
                   run / "config.yaml")
    gone = fine_tuned_from(str(run / "checkpoint.pt"))
    assert gone["init_iterations"] is None
    assert "(its own iterations unknown)" in markdown_report(
        {}, {"training_iterations": 5, "fine_tuned_from": gone})
