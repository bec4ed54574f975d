"""``examples/eval_shipped_policy_gym.py``: the shipped policy evaluated through the Gymnasium
environment takes the same actions with the same outcomes as ``pushgrasp-eval`` (the oracle: the
app's own episode log), on the same seed, with the app's default ``learn_online=true`` (the
example learns through the agent, as the app does).

One scenario (challenging/00), two runs of at most three actions."""

import importlib.util
import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

pytest.importorskip("gymnasium", reason="Gymnasium is not installed: pip install "
                    "'pushgrasp[gym]' to test pushgrasp.envs")

from pushgrasp.apps.config import CONFIG_MODULE, register  # noqa: E402
from pushgrasp.apps.eval import run_eval  # noqa: E402

register()
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "eval_shipped_policy_gym.py"
COMPARED = ("n_objects", "primitive", "rotation", "row", "col", "q_value", "executed",
            "grasp_success", "change_detected", "objects_left", "pushed_out", "removed", "fault",
            "position")


def load_example():
    spec = importlib.util.spec_from_file_location("eval_shipped_policy_gym", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_gives_the_episodes_of_pushgrasp_eval(tmp_path):
    runs, max_actions, seed = 2, 3, 0
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        cfg = compose("eval", overrides=["preset=paper", "scenarios=[challenging/00]",
                                         f"runs={runs}",
                                         f"max_actions={max_actions}", f"seed={seed}",
                                         "qmap_pngs=0", "progress=false",
                                         f"output_dir={tmp_path}"])
        paths = run_eval(cfg, str(tmp_path))
    app = [json.loads(line) for line in open(paths["episodes"])]
    assert app and all(r["scenario"] == "challenging/00" for r in app)
    by_run = [[{k: r[k] for k in COMPARED} for r in app if r["run"] == k] for k in range(runs)]

    episodes = load_example().evaluate("challenging/00", runs=runs, seed=seed,
                                       max_actions=max_actions)
    mine = [[{k: r[k] for k in COMPARED} for r in rows] for rows in episodes]
    assert len(mine) == runs and all(mine)
    assert mine == by_run
    # the example's rewards are the paper's for those outcomes
    for rows in episodes:
        for r in rows:
            want = (1.0 if r["grasp_success"] else 0.0) if r["primitive"] == "grasp" else (
                0.5 if r["change_detected"] and r["executed"] else 0.0)
            assert r["reward"] == want
