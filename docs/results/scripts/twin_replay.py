"""twin_replay.py BACKEND RUN REPEATS [overrides]: one action sequence replayed on challenging/02.

From the start of run RUN of challenging/02 (seed [0, RUN], preset=paper), the grasps the
shipped policy chose in the simulation, (rotation 15, pixel 149, 141) then (24, 93, 109), are
executed REPEATS times on robot=sim or robot=twin (time_scale 4, unlocks confirmed). Prints, per
grasp: eq. 42's success, the target, the MuJoCo tool0 position when the close is commanded and
MuJoCo's finger gap from then on (mm, every 50 ms of simulated time, 3 s at most).
SCENARIO and GRASPS ("rotation,row,col;...") in the environment replay others.
Example: python docs/results/scripts/twin_replay.py twin 5 3
         SCENARIO=challenging/00 GRASPS="10,173,42;3,90,106" python ... twin 4 2"""
import json
import os
import sys

import numpy as np
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, build_world, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import start_run
from pushgrasp.workcell import Action

register()
backend, run, repeats, over = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
base = ["preset=paper"] + (["robot=twin", "robot.time_scale=4", "robot.confirm_unlock=true"]
                           if backend == "twin" else [])
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=base + over)
device = build_world(cfg, 0)
cell = build_workcell(cfg, load_scenario(os.environ.get("SCENARIO", "challenging/02")), 0,
                      world=device)
cell.connect()
case = list(cell.testcase)
twin = backend == "twin"
world = device.world if twin else device
gaps: list[tuple[float, float]] = []  # (simulated time, finger gap) after each physics step
if twin:
    plant_step = device.plant.step

    def recording_step(dt, q, qd, qdd):
        plant_step(dt, q, qd, qdd)
        gaps.append((float(world.data.time), float(world.finger_width)))

    device.plant.step = recording_step
else:
    step_once = world.step_once

    def recording_step_once():
        step_once()
        gaps.append((float(world.data.time), float(world.finger_width)))

    world.step_once = recording_step_once
at_close: dict = {}
close = cell.gripper.close


def recording_close(force=None):
    if twin:
        with device.controller.lock:
            at_close.update(tool0=world.data.xpos[world.tool0_id].copy(), t=world.data.time)
    else:
        at_close.update(tool0=world.data.xpos[world.tool0_id].copy(), t=world.data.time)
    return close(force)


cell.gripper.close = recording_close
grasps = [Action("grasp", *(int(v) for v in g.split(",")), 0.0)
          for g in os.environ.get("GRASPS", "15,149,141;24,93,109").split(";")]
for rep in range(repeats):
    start_run(cfg, cell, case, np.random.default_rng([0, run]))
    for k, action in enumerate(grasps):
        hm = cell.observe()
        gaps.clear()
        at_close.clear()
        outcome = cell.execute(action, hm)
        t = np.array([g[0] for g in gaps])
        w = np.array([g[1] for g in gaps])
        i = int(np.searchsorted(t, at_close.get("t", 0.0)))
        after = w[i:][t[i:] <= t[i] + 3.0] if i < len(w) else np.zeros(0)
        print(json.dumps({
            "backend": backend, "repeat": rep, "grasp": k, "success": outcome.grasp_success,
            "target": [round(v, 5) for v in outcome.position], "fault": outcome.fault,
            "tool0_at_close": np.round(at_close.get("tool0", np.zeros(3)), 5).tolist(),
            "gap_mm_every_50ms": [round(float(x) * 1e3, 1) for x in after[::25]]}), flush=True)
cell.disconnect()
