"""The train app's pieces: running statistics, run directory choice, what a resumed run keeps."""

import math
import os
import time

import pytest
from omegaconf import OmegaConf

from pushgrasp.apps.train import RunningStats, latest_run, resolve_run_dir, resumed_config


def test_running_stats():
    s = RunningStats(window=2)
    assert math.isnan(s._rate(s.grasps))
    for row in [{"primitive": "grasp", "grasp_success": True, "epsilon": 0.5},
                {"primitive": "push", "change_detected": False, "epsilon": 0.49},
                {"primitive": "grasp", "grasp_success": False, "epsilon": 0.48},
                {"primitive": "grasp", "grasp_success": False, "epsilon": 0.47}]:
        s.add(row)
    assert s.postfix() == {"grasp": "0.00", "push": "0.00", "eps": "0.470"}  # window of 2
    s.add({"primitive": "grasp", "grasp_success": True})
    assert s.postfix()["grasp"] == "0.50"


def test_run_dir_choice(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_run_dir(None, False, "hydra/out") == "hydra/out"
    assert resolve_run_dir("mine", True, "x") == "mine"
    with pytest.raises(FileNotFoundError, match="resume=true"):
        resolve_run_dir(None, True, "x")
    for name in ("a", "b", "c"):
        os.makedirs(f"runs/train/{name}")
    (tmp_path / "runs/train/a/checkpoint.pt").write_bytes(b"x")
    time.sleep(0.01)
    (tmp_path / "runs/train/b/checkpoint.pt").write_bytes(b"x")
    os.utime("runs/train/a", (time.time() - 100, time.time() - 100))
    assert latest_run() == os.path.join("runs", "train", "b")  # c has no checkpoint
    assert resolve_run_dir(None, True, "x") == os.path.join("runs", "train", "b")


@pytest.fixture
def saved_run(tmp_path):
    """A run directory whose config.yaml was written by a light-preset start."""
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import CONFIG_MODULE, register
    from pushgrasp.apps.train import write_run_config

    register()
    run = str(tmp_path / "run")
    os.makedirs(run)
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        write_run_config(compose("train", overrides=[
            "model=light", "iterations=300", "agent.gamma=0.4", "seed=7"]), run)

        def resume(*extra):
            overrides = ["resume=true", f"run_dir={run}", *extra]
            return resumed_config(compose("train", overrides=overrides), run, overrides)

        yield run, resume


def test_resume_takes_the_saved_config(saved_run):
    run, resume = saved_run
    cfg = resume()  # no override repeated: the command line's defaults (paper model) lose
    assert (cfg.model.name, cfg.iterations, cfg.agent.gamma, cfg.seed) == ("light", 300, 0.4, 7)
    assert cfg.resume is True and cfg.run_dir == run
    assert resume("iterations=500", "progress=false").iterations == 500  # run control: given anew
    # repeating the run's own settings is fine
    assert resume("model=light", "agent.gamma=0.4", "seed=7").model.name == "light"


def test_resume_refuses_conflicting_overrides_by_name(saved_run):
    _, resume = saved_run
    with pytest.raises(ValueError) as err:
        resume("model=paper", "agent.gamma=0.5", "iterations=400")
    msg = str(err.value)
    assert "model (the run: light, given: paper)" in msg
    assert "agent.gamma (the run: 0.4, given: 0.5)" in msg
    assert "iterations" not in msg.split("settings:")[1].split(";")[0]  # run control is allowed
    with pytest.raises(ValueError, match=r"robot \(the run: sim, given: real\)"):
        resume("robot=real")


def test_resume_without_a_saved_config_keeps_the_given_one(tmp_path):
    cfg = OmegaConf.create({"resume": True, "iterations": 3})
    assert resumed_config(cfg, str(tmp_path), ["resume=true"]) is cfg


def test_the_former_simulation_contact_stop_key_fails_in_one_line_naming_the_new(
        tmp_path, monkeypatch, capsys):
    """``robot.arm.contact_stop_force`` (the simulation's former key) stops pushgrasp-train at
    start-up, exit status 2, one line naming ``robot.contact_stop_force`` (the real arm's key,
    now both backends')."""
    import sys

    from pushgrasp.apps.train import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.setattr(sys, "argv", [
        "pushgrasp-train", "model=light", "iterations=1", f"run_dir={tmp_path / 'run'}",
        "progress=false", "robot.arm.contact_stop_force=150", f"hydra.run.dir={tmp_path}"])
    with pytest.raises(SystemExit) as exit_:
        main()
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert exit_.value.code == 2 and len(err) == 1, err
    assert err[0].startswith("pushgrasp-train: ") and "is now robot.contact_stop_force" in err[0]
    assert not os.path.exists(tmp_path / "run" / "log.jsonl")


def test_resuming_a_run_saved_with_the_former_contact_stop_key_names_the_new(tmp_path):
    """A run saved before the rename (``robot.arm.contact_stop_force`` in its config.yaml) is
    refused at resume in one line naming the file and ``robot.contact_stop_force``."""
    from pushgrasp.apps.train import _saved_run_config

    (tmp_path / "config.yaml").write_text(
        "robot:\n  backend: sim\n  arm:\n    contact_stop_force: 0.0\n")
    with pytest.raises(ValueError) as err:
        _saved_run_config(str(tmp_path))
    msg = str(err.value)
    assert "\n" not in msg and str(tmp_path / "config.yaml") in msg
    assert "robot.arm.contact_stop_force is now robot.contact_stop_force" in msg
