"""grasp_probe.py FORCE RUNS [overrides]: can the RG2 grasp a block inside a packed grid?

Over RUNS packed training scenes (``scenario=train scenario.layout=packed``, seeded [0, run]),
every block with another block within 3 mm is grasped at its centre with the paper's primitives
(full opening), the jaw along each of the block's two axes (AXES=4: and its two diagonals),
each grasp from the same fresh reset, with ``robot.contact_stop_force=FORCE`` (0: the
descent presses on to a stall). Each grasp is classed on the heightmap before it: ``clear``
where some opening up to the full one lets both RG2 pads land clear of everything (the
primitives' own landing check, ``perception.grasp_opening.clear_opening``), else ``blocked``.
Prints, per class (with AXES=4 also per jaw direction, ``axis_`` or ``diagonal_``): grasps,
success (eq. 42), grasps that lifted more than one object, and the mean over grasps of the
largest horizontal displacement of any other object.
Example: AXES=4 python grasp_probe.py 150 12"""
import collections
import json
import math
import os
import sys
import time

import numpy as np
from hydra import compose, initialize_config_module
from neighbours import nearest_distances

from pushgrasp.apps.build import build_workcell, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register
from pushgrasp.control.config import grasp_full_opening, grasp_tip_height
from pushgrasp.control.primitives import grasp
from pushgrasp.perception.grasp_opening import clear_opening

register()
force, runs, over = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
axes = int(os.environ.get("AXES", "2"))
if axes not in (2, 4):
    sys.exit(f"AXES must be 2 (the block's axes) or 4 (and its diagonals), got {axes}")
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["checkpoint=x", f"robot.contact_stop_force={force}"]
                  + over)
scenario = load_scenario("train")
scenario.layout = "packed"
cell = build_workcell(eval_config(cfg), scenario, seed=0)
pc = cell.primitive_cfg
full = grasp_full_opening(pc, cell.gripper.max_width)
stats = collections.defaultdict(lambda: [0, 0, 0, 0.0])  # grasps, successes, multi, sum disp
t0 = time.time()


def fresh(run: int) -> None:
    cell.rng = np.random.default_rng([0, run])
    cell.reset()


def packed_blocks() -> list[str]:
    """Names of the blocks with another block within 3 mm."""
    return [name for name, dist in nearest_distances(cell.scene).items() if dist < 0.003]


for run in range(runs):
    fresh(run)
    for name in packed_blocks():
        for axis in range(axes):
            fresh(run)
            poses = cell.scene.object_poses()
            T = poses[name]
            x, y = T[0, 3], T[1, 3]
            theta = math.atan2(T[1, 0], T[0, 0]) + axis * math.pi / axes
            height = np.asarray(cell.observe().height)
            row, col = cell.view.xy_to_pixel(x, y)
            surface = float(height[row, col])
            opening = clear_opening(height, row, col, theta, grasp_tip_height(pc, surface),
                                    cell.view, full, 0.0, pc.finger_thickness, pc.finger_width)
            kind = "clear" if opening is not None else "blocked"
            cell.scene.watch_lifts()
            try:
                ok = grasp(cell.arm, cell.gripper, x, y, cell.workspace.z_table + surface, theta,
                           cell.workspace, pc)
            except Exception:  # refused (out of reach) or a simulator fault: counted apart
                stats[kind + "_not_run"][0] += 1
                continue
            lifted = cell.scene.lifted_since_watch()
            after = cell.scene.object_poses()
            shift = max([float(np.linalg.norm(after[n][:2, 3] - poses[n][:2, 3]))
                         for n in after if n not in lifted and n != name] or [0.0])
            keys = [kind, kind + ("_success" if ok else "_failure")]
            if axes == 4:
                keys.append(("axis_" if axis % 2 == 0 else "diagonal_") + kind)
            for key in keys:
                s = stats[key]
                s[0] += 1
                s[1] += bool(ok)
                s[2] += len(lifted) > 1
                s[3] += shift
print(json.dumps({"force": force, "runs": runs, "axes": axes, "overrides": over,
                  "seconds": round(time.time() - t0),
                  **{k: {"grasps": v[0], "success": round(v[1] / max(v[0], 1), 3),
                         "lifted_several": v[2],
                         "mean_max_shift_mm": round(1000 * v[3] / max(v[0], 1), 1)}
                     for k, v in sorted(stats.items())}}))
