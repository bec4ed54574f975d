"""End to end in the simulation: train the light preset a few iterations, resume, evaluate.

The report's numbers are recomputed here from the episode log by hand-written counting (not by
``learning.metrics``), and must agree with ``report.json`` and the ``report.md`` table.
"""

import json
import os

import cv2
import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import run_eval
from pushgrasp.apps.plot import read_log
from pushgrasp.apps.report import QMAP_SIZE
from pushgrasp.apps.train import run_train

register()

TINY_MODEL = ["model=light", "model.light_channels=[8,16,16]", "model.head_channels=8",
              "model.trunk_stride=8", "model.device=cpu"]


def recompute(rows):
    """Completion, eq. 46, the grasp-to-push ratio (VPG's: grasp attempts / actions of the
    completed runs) and efficiency (%) of one scenario from its log rows."""
    runs = {}
    for r in rows:
        runs.setdefault(r["run"], []).append(r)
    completed, grasp_rates, efficiencies, shares = 0, [], [], []
    for run_rows in runs.values():
        run_rows.sort(key=lambda r: r["step"])
        n = run_rows[0]["n_objects"]
        fails = g_ok = g_att = 0
        used = []
        cleared = False
        for r in run_rows:
            used.append(r)
            ok_g = r["primitive"] == "grasp" and r["executed"] and r["grasp_success"]
            ok_p = r["primitive"] == "push" and r["executed"] and r["change_detected"]
            g_att += r["primitive"] == "grasp"
            g_ok += ok_g
            fails = 0 if (ok_g or ok_p) else fails + 1
            if r["reset"] not in (None, "empty workspace", "object out of workspace"):
                break  # a fault
            if r["objects_left"] == 0:
                cleared = not r["pushed_out"]
                break
            if fails > 10:
                break
        completed += cleared
        if cleared:
            shares.append(100.0 * g_att / len(used))
        if g_att:
            grasp_rates.append(100.0 * g_ok / g_att)
        lost = used[-1]["pushed_out"] or 0
        efficiencies.append(100.0 * min(g_ok, n - used[-1]["objects_left"] - lost) / len(used))
    return {"completion": 100.0 * completed / len(runs),
            "grasp_success": sum(grasp_rates) / len(grasp_rates) if grasp_rates else None,
            "grasp_to_push_ratio": sum(shares) / len(shares) if shares else None,
            "action_efficiency": sum(efficiencies) / len(efficiencies)}


@pytest.mark.slow
def test_train_then_evaluate_challenging_case(tmp_path):
    train_dir = str(tmp_path / "train")
    eval_dir = str(tmp_path / "eval")
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        tcfg = compose("train", overrides=[
            *TINY_MODEL, "iterations=4", f"run_dir={train_dir}", "progress=false",
            "plot_every=2", "trainer.checkpoint_every=2", "replay.capacity=16"])
        run_train(tcfg)
        first = read_log(os.path.join(train_dir, "log.jsonl"))
        assert [r["iteration"] for r in first] == [0, 1, 2, 3]
        with pytest.raises(FileExistsError, match="resume=true"):
            run_train(tcfg)  # the same run_dir again without resume: refused, nothing written
        # resume names the run only: the tiny light model and the rest come from its config.yaml
        again = ["resume=true", f"run_dir={train_dir}", "iterations=6"]
        run_train(compose("train", overrides=again), overrides=again)
        ecfg = compose("eval", overrides=[
            "preset=paper", *TINY_MODEL, f"checkpoint={train_dir}", "scenarios=[challenging/00]",
            "runs=1", "max_actions=6", "qmap_pngs=2", f"output_dir={eval_dir}", "progress=false"])
        paths = run_eval(ecfg, eval_dir)
        # any test-case file: scenario=file, reported under its own name
        case = tmp_path / "two_cubes.txt"
        case.write_text("cube 1 0 0 -0.55 0.0 0.025 0 0 0\ncube 0 0 1 -0.40 0.1 0.025 0 0 0.3\n")
        fcfg = compose("eval", overrides=[
            "preset=paper", f"checkpoint={train_dir}/checkpoint.pt", "scenario=file",
            f"scenario.testcase={case}", "runs=2", "max_actions=2", "qmap_pngs=0",
            "primitives.grasp_force=20",
            f"output_dir={tmp_path / 'eval_file'}", "progress=false"])
        fpaths = run_eval(fcfg, str(tmp_path / "eval_file"))

    # the run directory: resolved config, log with one row per iteration, checkpoint, curves
    assert os.path.isfile(os.path.join(train_dir, "config.yaml"))
    logs = [f for f in os.listdir(train_dir) if f.endswith((".jsonl", ".csv"))]
    assert logs, os.listdir(train_dir)
    log_rows = read_log(os.path.join(train_dir, logs[0]))
    assert [r["iteration"] for r in log_rows] == list(range(6))  # resumed: no gap, no duplicate
    assert any(f.endswith(".pt") for _, _, fs in os.walk(train_dir) for f in fs)
    curves = cv2.imread(os.path.join(train_dir, "learning_curves.png"))
    assert curves is not None and curves.size > 0

    # the report agrees with the episode log
    rows = [json.loads(line) for line in open(paths["episodes"])]
    assert rows and {r["scenario"] for r in rows} == {"challenging/00"}
    assert len(rows) <= 6
    report = json.load(open(paths["json"]))
    got = report["scenarios"]["challenging/00"]["metrics"]
    want = recompute(rows)
    for key, value in want.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(value), key
    md = open(paths["markdown"]).read()
    line = next(ln for ln in md.splitlines() if ln.startswith("| challenging/00 "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == f"{want['completion']:.1f} %"
    assert "Table 3." in md and "eq. 46" in md
    assert "- trained for: 6 training iterations" in md  # the resumed run's checkpoint
    assert "- primitives: the defaults (the paper's)" in md
    assert report["meta"]["primitives_changed"] == {}
    assert report["meta"]["primitives"]["grasp_force"] == 40.0

    # Q-map PNGs of the expected size, not blank
    pngs = report["meta"]["qmaps"]
    assert len(pngs) == min(2, len(rows))
    for p in pngs:
        img = cv2.imread(os.path.join(eval_dir, p))
        assert img is not None and img.shape == QMAP_SIZE + (3,) and img.std() > 1.0

    frep = json.load(open(fpaths["json"]))
    assert list(frep["scenarios"]) == ["two_cubes"]
    assert frep["scenarios"]["two_cubes"]["metrics"]["runs"] == 2
    assert all(r["n_objects"] == 2 for r in frep["scenarios"]["two_cubes"]["runs"])
    fmd = open(fpaths["markdown"]).read()
    assert "Other scenarios" in fmd
    # a report names the primitives it was measured with where they are not the defaults
    assert frep["meta"]["primitives_changed"] == {"grasp_force": 20.0}
    assert frep["meta"]["primitives_unlike_training"] == {"grasp_force": [40.0, 20.0]}
    assert report["meta"]["primitives_unlike_training"] == {}  # evaluated as trained
    assert "- primitives: `grasp_force=20.0` (the rest the defaults)" in fmd
