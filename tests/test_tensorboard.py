"""``logger.tensorboard=true``: the event files of ``pushgrasp-train`` and ``pushgrasp-eval``,
read back with TensorBoard's own event reader and checked against the JSONL logs and the
report they mirror (the oracle), a resumed run included.

The tiny light preset trains a handful of iterations."""

import json
import shutil
import sys

import pytest
from hydra import compose, initialize_config_module

pytest.importorskip("tensorboard", reason="TensorBoard is not installed: pip install "
                    "'pushgrasp[tensorboard]' to test apps.tensorboard")

from pushgrasp.apps.config import CONFIG_MODULE, register  # noqa: E402
from pushgrasp.apps.eval import run_eval  # noqa: E402
from pushgrasp.apps.plot import read_log  # noqa: E402
from pushgrasp.apps.train import run_train  # noqa: E402

register()

TINY = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
        "model.trunk_stride=8", "model.device=cpu", "progress=false"]
TRAIN = [*TINY, "plot_every=0", "replay.capacity=8", "scenario.n_objects=3",
         "logger.tensorboard=true", "plot_window=2", "trainer.checkpoint_every=2"]


def compose_app(app, overrides):
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return compose(app, overrides=overrides)


def events(directory):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(directory), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    return acc


def series(acc, tag):
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def test_training_scalars_follow_the_log_and_a_resume_does_not_repeat_steps(tmp_path):
    run = tmp_path / "run"
    run_train(compose_app("train", [*TRAIN, f"run_dir={run}", "iterations=2"]))
    at_two = tmp_path / "checkpoint_at_2.pt"
    shutil.copy(run / "checkpoint.pt", at_two)
    run_train(compose_app("train", [*TRAIN, f"run_dir={run}", "iterations=4", "resume=true"]))
    # a crash after iteration 3 before its checkpoint: the run resumes from iteration 2 and
    # logs iterations 2 and 3 again
    shutil.copy(at_two, run / "checkpoint.pt")
    run_train(compose_app("train", [*TRAIN, f"run_dir={run}", "iterations=5", "resume=true"]))

    rows = read_log(str(run / "log.jsonl"))
    assert [r["iteration"] for r in rows] == list(range(5))
    acc = events(run / "tb")
    tags = set(acc.Tags()["scalars"])
    assert {"success/grasp_2", "success/push_2", "train/loss", "train/td_error",
            "train/epsilon", "train/q_value", "train/learning_rate", "seconds/sim",
            "seconds/perception", "seconds/network", "seconds/select", "seconds/label",
            "seconds/update", "seconds/total"} <= tags
    for tag, key in (("train/loss", "loss"), ("train/td_error", "td_error"),
                     ("train/epsilon", "epsilon"), ("train/q_value", "q_value"),
                     ("seconds/total", "seconds_total")):
        got = series(acc, tag)
        assert [s for s, _ in got] == list(range(5)), tag  # every step once, in order
        assert [v for _, v in got] == pytest.approx([r[key] for r in rows], rel=1e-6), tag
    assert [v for _, v in series(acc, "train/learning_rate")] == pytest.approx([1e-4] * 5)
    grasps = [r for r in rows if r["primitive"] == "grasp"]
    if grasps:  # the moving rate over the last 2 grasps, at the row of each
        step = grasps[-1]["iteration"]
        last = [bool(r["grasp_success"]) for r in grasps[-2:]]
        assert dict(series(acc, "success/grasp_2"))[step] == pytest.approx(sum(last) / len(last))


def test_evaluation_writes_each_scenarios_metrics_and_a_qmap_per_run(tmp_path):
    train = tmp_path / "train"
    run_train(compose_app("train", [*TINY, f"run_dir={train}", "iterations=2", "plot_every=0",
                                    "replay.capacity=4"]))
    out = tmp_path / "eval"
    paths = run_eval(compose_app("eval", [*TINY, f"checkpoint={train}",
                                          "scenarios=[challenging/00]", "runs=2",
                                          "max_actions=1", "qmap_pngs=0", f"output_dir={out}",
                                          "logger.tensorboard=true",
                                          "logger.qmap_images=true"]), str(out))
    report = json.load(open(paths["json"]))
    metrics = report["scenarios"]["challenging/00"]["metrics"]
    acc = events(out / "tb")
    for key in ("completion", "grasp_success_pooled", "actions", "grasp_attempts"):
        got = series(acc, f"challenging/00/{key}")
        if metrics[key] is None:
            assert got == []
            continue
        assert got == [(2, pytest.approx(metrics[key]))]  # at the checkpoint's 2 iterations
    actions = series(acc, "challenging/00/run/actions")
    assert actions == [(0, 1.0), (1, 1.0)]  # max_actions=1
    images = acc.Images("challenging/00/qmap")
    assert [i.step for i in images] == [0, 1] and images[0].width > 0


def test_without_tensorboard_training_fails_at_start_up(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboard", None)
    with pytest.raises(ValueError, match=r"^logger.tensorboard=true needs TensorBoard, which is "
                                         r"not installed: pip install 'pushgrasp\[tensorboard\]'$"):
        run_train(compose_app("train", [*TRAIN, f"run_dir={tmp_path}", "iterations=1"]))
    assert not (tmp_path / "log.jsonl").exists()  # nothing ran
    with pytest.raises(ValueError, match=r"pushgrasp\[tensorboard\]"):
        run_eval(compose_app("eval", [*TINY, "logger.tensorboard=true",
                                      f"output_dir={tmp_path}"]), str(tmp_path))
