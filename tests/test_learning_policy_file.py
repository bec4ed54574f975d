"""Policy files: export from a checkpoint, weights-only loading, checksum, the export command."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from pushgrasp.apps import export
from pushgrasp.learning.agent import Agent
from pushgrasp.learning.config import (
    AgentConfig,
    LearningConfig,
    ModelConfig,
    ReplayConfig,
    TrainerConfig,
)
from pushgrasp.learning.policy_file import (
    FORMAT,
    PolicyFileError,
    export_policy,
    is_policy_file,
    load_policy,
    sha256,
)
from pushgrasp.learning.synthetic import SyntheticWorkcell
from pushgrasp.learning.trainer import Trainer

SIZE = 64


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    model = ModelConfig(name="tiny", trunk="light", trunk_scale=0.5, trunk_stride=4,
                        light_channels=[8, 8, 8], light_dilations=[1, 1, 2], head_channels=8,
                        device="cpu", precision="fp32")
    cfg = LearningConfig(model=model, agent=AgentConfig(target_sync_every=3),
                         replay=ReplayConfig(capacity=32),
                         trainer=TrainerConfig(iterations=5, run_dir=str(run)))
    t = Trainer(cfg, SyntheticWorkcell(size=SIZE, n_objects=3, seed=0, block_half=4,
                                       push_pixels=8))
    t.run()
    return run, t.agent


def heightmap(seed=0):
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 255, (SIZE, SIZE, 3), dtype=np.uint8),
            (rng.random((SIZE, SIZE)) * 0.05).astype(np.float32))


def test_exported_policy_is_weights_only_small_and_acts_like_the_checkpoint(trained, tmp_path):
    run, agent = trained
    out = tmp_path / "p.pt"
    meta = export_policy(str(run / "checkpoint.pt"), str(out), {"seed": 0})
    raw = torch.load(out, weights_only=True)  # plain tensors and types only
    assert raw["format"] == FORMAT and raw["iterations"] == 5 == meta["iterations"]
    assert set(raw) == {"format", "version", "config", "heightmap_size", "iterations", "numerics",
                        "online"}
    assert raw["numerics"]["precision"] == "fp32"  # as trained, kept where the model says auto
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["sha256"] == sha256(str(out)) and side["provenance"] == {"seed": 0}
    assert out.stat().st_size < (run / "checkpoint.pt").stat().st_size / 5  # no replay inside
    # the network is rebuilt from the file's own config alone, and chooses what training chose
    rebuilt = Agent.from_checkpoint(str(out))
    assert rebuilt.model_cfg == ModelConfig(**raw["config"]["model"])
    assert rebuilt.amp_dtype is None  # evaluated in the fp32 it was trained in
    color, height = heightmap()
    mine, theirs = rebuilt.q_maps(color, height), agent.q_maps(color, height)
    for p in mine:
        torch.testing.assert_close(mine[p], theirs[p])
    rng = np.random.default_rng(0)
    assert rebuilt.select(color, height, 0, rng, explore=False).action == agent.select(
        color, height, 0, rng, explore=False).action


def test_a_changed_policy_file_fails_its_checksum(trained, tmp_path):
    run, _ = trained
    out = tmp_path / "p.pt"
    export_policy(str(run / "checkpoint.pt"), str(out))
    data = bytearray(out.read_bytes())
    data[len(data) // 2] ^= 0xFF
    out.write_bytes(bytes(data))
    with pytest.raises(PolicyFileError, match="SHA-256"):
        load_policy(str(out))


def test_files_that_are_not_policies_are_told_apart(trained, tmp_path):
    run, _ = trained
    assert not is_policy_file(str(run / "checkpoint.pt"))
    text = tmp_path / "README.md"
    text.write_text("# not weights\n")
    assert not is_policy_file(str(text))
    with pytest.raises(PolicyFileError, match="cannot be read as a policy file"):
        load_policy(str(text))
    with pytest.raises(PolicyFileError, match="does not exist"):
        load_policy(str(tmp_path / "missing.pt"))


def test_export_command_records_the_run(trained, tmp_path, capsys):
    run, _ = trained
    out = tmp_path / "cmd.pt"
    assert export.main([str(run), str(out), "--command", "pushgrasp-train x=1"]) == 0
    prov = json.loads((tmp_path / "cmd.json").read_text())["provenance"]
    assert prov["command"] == "pushgrasp-train x=1" and prov["log_iterations"] == 5
    assert prov["cpu_at_export"] and "grasp_success_last_200" in prov
    assert "[export]" in capsys.readouterr().out
    assert export.main([str(tmp_path / "nowhere"), str(out)]) == 2
    assert export.main([str(run), str(tmp_path / "bad.txt")]) == 2


def test_export_records_the_training_primitives_and_eval_names_what_it_changes(trained, tmp_path):
    """pushgrasp-export copies the run's primitives into the sidecar; pushgrasp-eval compares
    them with its own and names each key it evaluates differently."""
    import shutil

    from omegaconf import OmegaConf

    from pushgrasp.apps.eval import primitives_unlike_training, training_primitives

    run, _ = trained
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    OmegaConf.save(OmegaConf.create({"seed": 0, "primitives": {"grasp_force": 40.0,
                                                                "grasp_landing": "any"}}),
                   copy / "config.yaml")
    out = tmp_path / "p.pt"
    assert export.main([str(copy), str(out)]) == 0
    prov = json.loads((tmp_path / "p.json").read_text())["provenance"]
    assert prov["primitives_during_training"] == {"grasp_force": 40.0, "grasp_landing": "any"}
    assert training_primitives(str(out)) == prov["primitives_during_training"]
    assert training_primitives(str(copy)) == prov["primitives_during_training"]  # the run dir
    assert training_primitives(str(run / "checkpoint.pt")) is None  # nothing recorded
    given = {"grasp_force": 10.0, "grasp_landing": "any", "grasp_opening": "fit"}
    assert primitives_unlike_training(str(out), given) == {"grasp_force": [40.0, 10.0]}
    assert primitives_unlike_training(str(out), dict(given, grasp_force=40.0)) == {}



def test_export_of_a_fine_tuning_names_the_weights_it_started_from(trained, tmp_path):
    """A run with ``trainer.init_weights`` (a fine-tuning) records that file and its SHA-256,
    and the run's scenario, so a shipped fine-tuned policy says what it was built on."""
    import shutil

    from omegaconf import OmegaConf

    run, _ = trained
    start = tmp_path / "start.pt"
    assert export.main([str(run), str(start)]) == 0
    copy = tmp_path / "ft"
    shutil.copytree(run, copy)
    OmegaConf.save(OmegaConf.create({"seed": 0, "trainer": {"init_weights": str(start)},
                                     "scenario": {"name": "train", "border_share": 0.3}}),
                   copy / "config.yaml")
    assert export.main([str(copy), str(tmp_path / "ft.pt")]) == 0
    prov = json.loads((tmp_path / "ft.json").read_text())["provenance"]
    assert prov["init_weights"] == str(start) and prov["init_weights_sha256"] == sha256(str(start))
    assert prov["scenario_during_training"] == {"name": "train", "border_share": 0.3}
    plain = json.loads((tmp_path / "start.json").read_text())["provenance"]
    assert "init_weights" not in plain  # a run from random weights names none


def test_a_policy_refuses_a_rotation_count_it_was_not_trained_with(trained, tmp_path):
    """No weight depends on model.num_rotations, so loading alone would not notice: a policy file,
    a training checkpoint and the shipped policy each refuse another count in one line naming
    both, and load with their own."""
    from pushgrasp.learning.checkpoint import CheckpointError, load_checkpoint
    from pushgrasp.learning.policy_file import shipped_policy_path

    run, agent = trained
    out = tmp_path / "policy.pt"
    export_policy(str(run / "checkpoint.pt"), str(out))
    shipped = shipped_policy_path()
    for path in (str(out), str(run / "checkpoint.pt"), shipped):
        saved = (load_policy(path) if is_policy_file(path) else load_checkpoint(path)
                 )["config"]["model"]
        assert saved["num_rotations"] == 36
        with pytest.raises(CheckpointError) as err:
            Agent.from_checkpoint(path, model=ModelConfig(**{**saved, "num_rotations": 16}))
        msg = str(err.value)
        assert "\n" not in msg and "num_rotations=36" in msg and "not 16" in msg
        assert Agent.from_checkpoint(path, model=ModelConfig(**saved)).model_cfg.num_rotations == 36
