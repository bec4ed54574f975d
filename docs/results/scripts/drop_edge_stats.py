"""drop_edge_stats.py SEED RUNS SCENARIO [overrides]: where the object centres of fresh scenes
settle (share within 1-5 cm of the workspace edge); BORDER=<share> sets scenario.border_share.

Example: python drop_edge_stats.py 1000 10 random26 robot.scene.drop_candidates=1
"""

import json
import os
import sys
import time

import numpy as np
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register

register()
seed, runs, scenario_name = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
overrides = sys.argv[4:]
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["checkpoint=x", *overrides])
scenario = load_scenario(scenario_name)
scenario.border_share = float(os.environ.get("BORDER", 0))
cell = build_workcell(eval_config(cfg), scenario, seed=seed)
ws = cell.workspace
edge_distances, in_workspace = [], []
start = time.time()
for run in range(runs):
    cell.rng = np.random.default_rng([seed, run])
    cell.reset()
    in_workspace.append(cell.scene.count_in_workspace())
    for c in cell.scene.object_centres().values():
        x, y = c[0], c[1]
        edge_distances.append(min(x - ws.x_min, ws.x_max - x, y - ws.y_min, ws.y_max - y))
d = np.array(edge_distances)
print(json.dumps({
    "over": overrides, "runs": runs, "objects": len(d), "in_ws_mean": float(np.mean(in_workspace)),
    "min_in_ws": int(min(in_workspace)),
    "within_1cm": float(np.mean(d < 0.01)), "within_2cm": float(np.mean(d < 0.02)),
    "within_3cm": float(np.mean(d < 0.03)), "within_5cm": float(np.mean(d < 0.05)),
    "median_edge_cm": float(np.median(d) * 100), "s_per_reset": (time.time() - start) / runs,
}))
