"""``pushgrasp-eval workers=N``: the runs spread over Ray workers give the same files.

An independent oracle: the single-process evaluation of the same checkpoint and seeds. Every
episode row (but its wall time), every per-run count and every metric of ``report.json`` must be
equal, and the Q-map PNGs of run 0 identical, with the single process at the workers' one torch
thread (fp32 kernels may round otherwise with other thread counts).
"""

import json

import cv2
import numpy as np
import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.train import run_train

register()

TINY = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
        "model.trunk_stride=8", "model.device=cpu", "progress=false"]


def test_workers_give_the_same_episodes_and_report(tmp_path, ray_local, eval_episodes):
    train_dir = tmp_path / "train"
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        run_train(compose("train", overrides=[*TINY, "iterations=2", f"run_dir={train_dir}",
                                              "plot_every=0", "replay.capacity=4"]))
        outs, rows = {}, {}
        for workers in (0, 2):  # each at one torch thread (conftest.eval_episodes)
            out = tmp_path / f"eval{workers}"
            cfg = compose("eval", overrides=[
                *TINY, f"checkpoint={train_dir}", "scenarios=[challenging/00,train]", "runs=2",
                "max_actions=2", "qmap_pngs=1", f"output_dir={out}", f"workers={workers}"])
            outs[workers], rows[workers] = eval_episodes(cfg, out)

    one, two = rows[0], rows[2]
    assert len({(r["scenario"], r["run"]) for r in one}) == 4  # 2 scenarios x 2 runs
    assert two == one
    rep = [json.load(open(outs[w]["json"])) for w in (0, 2)]
    assert rep[1]["scenarios"] == rep[0]["scenarios"]
    assert rep[1]["meta"]["qmaps"] == rep[0]["meta"]["qmaps"] and len(rep[0]["meta"]["qmaps"]) == 2
    for rel in rep[0]["meta"]["qmaps"]:
        a, b = (cv2.imread(str(tmp_path / f"eval{w}" / rel)) for w in (0, 2))
        assert a is not None and np.array_equal(a, b)


def test_workers_without_ray_say_how_to_install(tmp_path, monkeypatch):
    import sys

    from pushgrasp.distributed.evaluation import WorkerPool

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"workers=2 needs Ray.*pushgrasp\[distributed\]"):
        WorkerPool(lambda: (lambda item: item), 2)
