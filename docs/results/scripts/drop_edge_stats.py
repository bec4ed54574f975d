"""drop_edge_stats.py SEED RUNS SCENARIO [overrides]: where the object centres of fresh scenes settle
(share within 1-5 cm of the workspace edge); BORDER=<share> sets scenario.border_share.
Example: python drop_edge_stats.py 1000 10 random26 robot.scene.drop_candidates=1"""
import sys, json, time
import numpy as np
from hydra import compose, initialize_config_module
from pushgrasp.apps.build import build_workcell, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, register
register()
seed = int(sys.argv[1]); runs = int(sys.argv[2]); scen = sys.argv[3]; over = sys.argv[4:]
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["checkpoint=x"] + over)
import os
sc = load_scenario(scen); sc.border_share = float(os.environ.get("BORDER", 0))
cell = build_workcell(cfg, sc, seed=seed)
ws = cell.scene._world.workspace
d = []; n_in = []; t0 = time.time()
for run in range(runs):
    cell.rng = np.random.default_rng([seed, run])
    cell.reset()
    cs = cell.scene._centres()
    n_in.append(cell.scene.count_in_workspace())
    for c in cs.values():
        d.append(min(c[0] - ws.x_min, ws.x_max - c[0], c[1] - ws.y_min, ws.y_max - c[1]))
d = np.array(d)
print(json.dumps({"over": over, "runs": runs, "objects": len(d), "in_ws_mean": float(np.mean(n_in)),
      "min_in_ws": int(min(n_in)),
      "within_1cm": float(np.mean(d < 0.01)), "within_2cm": float(np.mean(d < 0.02)),
      "within_3cm": float(np.mean(d < 0.03)), "within_5cm": float(np.mean(d < 0.05)),
      "median_edge_cm": float(np.median(d) * 100), "s_per_reset": (time.time() - t0) / runs}))
