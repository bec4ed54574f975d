"""The train app's pieces: running statistics of the progress bar, run directory choice."""

import math
import os
import time

import pytest
from omegaconf import OmegaConf

from pushgrasp.apps.train import RunningStats, latest_run, resolve_run_dir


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
    cfg = OmegaConf.create({"run_dir": None, "resume": False})
    assert resolve_run_dir(cfg, "hydra/out") == "hydra/out"
    assert resolve_run_dir(OmegaConf.create({"run_dir": "mine", "resume": True}), "x") == "mine"
    with pytest.raises(SystemExit, match="resume=true"):
        resolve_run_dir(OmegaConf.create({"run_dir": None, "resume": True}), "x")
    for name in ("a", "b", "c"):
        os.makedirs(f"runs/train/{name}")
    (tmp_path / "runs/train/a/checkpoint.pt").write_bytes(b"x")
    time.sleep(0.01)
    (tmp_path / "runs/train/b/checkpoint.pt").write_bytes(b"x")
    os.utime("runs/train/a", (time.time() - 100, time.time() - 100))
    assert latest_run() == os.path.join("runs", "train", "b")  # c has no checkpoint
    assert resolve_run_dir(OmegaConf.create({"run_dir": None, "resume": True}), "x") == \
        os.path.join("runs", "train", "b")
