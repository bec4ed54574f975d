"""``pushgrasp-train -m ablation=...`` runs as a hydra multirun and its runs plot together."""

import os
import subprocess
import sys

import cv2
import pytest
from omegaconf import OmegaConf

from pushgrasp.apps.plot import find_logs, run_label

TINY = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
        "model.device=cpu", "iterations=2", "progress=false", "plot_every=0",
        "trainer.checkpoint_every=2", "replay.capacity=8"]


@pytest.mark.slow
def test_ablation_multirun_plots_together(tmp_path):
    sweep = tmp_path / "sweep"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    cmd = [sys.executable, "-m", "pushgrasp.apps.train", "-m", "ablation=full,grasp_only",
           *TINY, f"hydra.sweep.dir={sweep}"]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    logs = find_logs(str(sweep))
    assert len(logs) == 2
    labels = sorted(run_label(p) for p in logs)
    assert labels == ["full", "grasp_only"]
    for log in logs:
        cfg = OmegaConf.load(os.path.join(os.path.dirname(log), "config.yaml"))
        assert cfg.ablation.grasp_only == (cfg.ablation.name == "grasp_only")
    out = tmp_path / "ablations.png"
    proc = subprocess.run([sys.executable, "-m", "pushgrasp.apps.plot", str(sweep), "--window",
                           "5", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    img = cv2.imread(str(out))
    assert img is not None and img.shape == (500, 800, 3)
