"""twin_contact_probe.py [overrides]: the contact force of a guarded descent on the twin.

challenging/00, run 4's start (seed [0, 4], preset=paper primitives=real, robot=twin at
time_scale 4, the 150 N force limit, robot.contact_stop_force=20): the grasps (rotation
10, pixel 173, 42), then (3, 90, 106), whose descent lands a finger on a block, twice. Prints
each grasp's outcome, the peak of the net contact force on the RG2 (MuJoCo's, per 2 ms tick, the
force the twin's force limit reads) and the force over the 14 ticks from the first above 20 N.
Example: python docs/results/scripts/twin_contact_probe.py primitives.linear_velocity=0.05"""
import sys

import numpy as np
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, build_world, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import start_run
from pushgrasp.workcell import Action

register()
over = sys.argv[1:]
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["preset=paper", "primitives=real", "robot=twin",
                                     "robot.time_scale=4", "robot.confirm_unlock=true",
                                     "robot.contact_stop_force=20"] + over)
twin = build_world(cfg, 0)
cell = build_workcell(cfg, load_scenario("challenging/00"), 0, world=twin)
cell.connect()
case = list(cell.testcase)
forces: list[float] = []
plant_step = twin.plant.step


def recording_step(dt, q, qd, qdd):
    plant_step(dt, q, qd, qdd)
    forces.append(float(np.linalg.norm(twin.plant.tcp_force())))


twin.plant.step = recording_step
for rep in range(2):
    start_run(cfg, cell, case, np.random.default_rng([0, 4]))
    for action in (Action("grasp", 10, 173, 42, 0.0), Action("grasp", 3, 90, 106, 0.0)):
        hm = cell.observe()
        forces.clear()
        outcome = cell.execute(action, hm)
        f = np.array(forces)
        i = int(np.argmax(f > 20.0))
        print(f"{' '.join(over) or 'defaults'}: repeat {rep}, grasp ({action.rotation}, "
              f"{action.row}, {action.col}): success {outcome.grasp_success}, fault "
              f"{(outcome.fault or '-').split(':')[0]}; peak {f.max():.0f} N; from the first "
              f"tick over 20 N: {np.round(f[i:i + 14]).astype(int).tolist()}", flush=True)
        if outcome.fault:
            break
cell.disconnect()
