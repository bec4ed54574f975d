"""cluster_stats.py SEED RUNS SCENARIO [overrides]: how clustered fresh scenes are.

Over RUNS resets of SCENARIO (seeded [SEED, run]), the share of objects with another object
within 2 mm ("touching") and within 1 cm (MuJoCo geom distances), and the share whose centre
settles more than 4.5 cm above the table. LAYOUT=packed sets scenario.layout; MARGIN=<m> changes
the random drop's margin (VPG's 0.10 m; a diagnosis, no config reaches it).
Example: LAYOUT=packed python cluster_stats.py 0 30 train"""
import dataclasses
import json
import os
import sys
import time

import mujoco
import numpy as np
from hydra import compose, initialize_config_module
from neighbours import nearest_distances

from pushgrasp.apps.build import build_workcell, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register
from pushgrasp.hal.sim.samplers import RandomDrop

register()
seed, runs, scen, over = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4:]
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["checkpoint=x"] + over)
sc = load_scenario(scen)
if os.environ.get("LAYOUT"):
    sc.layout = os.environ["LAYOUT"]
cell = build_workcell(eval_config(cfg), sc, seed=seed)
if os.environ.get("MARGIN") and isinstance(cell.sampler, RandomDrop):  # the drop's, not packed
    cell.sampler = dataclasses.replace(cell.sampler, margin=float(os.environ["MARGIN"]))
touch = near = high = total = 0
t0 = time.time()
for run in range(runs):
    cell.rng = np.random.default_rng([seed, run])
    cell.reset()
    scene = cell.scene
    m, d = scene.world.model, scene.world.data
    mujoco.mj_forward(m, d)
    objs = scene.live_objects()
    nearest = list(nearest_distances(scene).values())
    touch += sum(x < 0.002 for x in nearest)
    near += sum(x < 0.01 for x in nearest)
    high += sum(d.xpos[o.body_id][2] > 0.045 for o in objs)
    total += len(objs)
print(json.dumps({"scenario": scen, "layout": sc.layout, "margin": os.environ.get("MARGIN"),
                  "overrides": over, "runs": runs, "objects": total,
                  "touching_2mm": round(touch / total, 3), "within_1cm": round(near / total, 3),
                  "centre_above_4.5cm": round(high / total, 3),
                  "s_per_reset": round((time.time() - t0) / runs, 3)}))
