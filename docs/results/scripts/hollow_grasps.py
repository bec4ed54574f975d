"""hollow_grasps.py SHAPE PRIMITIVES [OVERRIDES...]: one hollow object (an open cup, bowl, tape
roll or mug) alone at x = -0.5, y = 0, upright; 4 grasps at each of 8 places (its centre; 1.5 cm
inside the wall; on the wall 3 mm in from its outer face; 1 cm outside it) x (jaw radial,
tangential), each at a seeded random bearing. Prints, per place, (landing check verdict, grasp
success, target z, fitted opening) for every grasp.

    python docs/results/scripts/hollow_grasps.py cup_medium landing_soft \
        primitives.grasp_straddle=true primitives.grasp_wall_thickness=0.015
"""
import math
import os
import sys

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
from hydra import compose, initialize_config_module  # noqa: E402

from pushgrasp.apps.build import build_workcell, load_testcase  # noqa: E402
from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register  # noqa: E402
from pushgrasp.workcell import Action  # noqa: E402

CENTRE_Z = {"cup_small": 0.03, "cup_medium": 0.041, "cup_large": 0.0485, "mug": 0.045,
            "bowl": 0.025, "tape_roll": 0.025}  # half height: the object stands on the table
RADIUS = {"cup_small": 0.03, "cup_medium": 0.0375, "cup_large": 0.045, "mug": 0.04,
          "bowl": 0.05, "tape_roll": 0.045}

shape, prim = sys.argv[1], sys.argv[2]
case = f"/tmp/hollow_{shape}.txt"
with open(case, "w") as f:
    f.write(f"{shape} 0.5 0.5 0.5 -0.5 0.0 {CENTRE_Z[shape]} 0 0 0\n")
register()
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["checkpoint=x", f"primitives={prim}", "scenario=file",
                                     f"scenario.testcase={case}"] + sys.argv[3:])
cfg = eval_config(cfg)
cell = build_workcell(cfg, cfg.scenario, 0)
cell.connect()
rng = np.random.default_rng(0)
r = RADIUS[shape]
for place, rad in {"centre": 0.0, "inside": r - 0.015, "wall": r - 0.003,
                   "outside": r + 0.01}.items():
    for jaw in ("radial", "tangential"):
        rows = []
        for _ in range(4):
            cell.testcase = load_testcase(case)
            cell.reset()
            hm = cell.observe()
            phi = rng.uniform(0, 2 * math.pi)
            row, col = cell.view.xy_to_pixel(-0.5 + rad * math.cos(phi), rad * math.sin(phi))
            angle = phi if jaw == "radial" else phi + math.pi / 2
            rot = int(round((angle % (2 * math.pi)) / (2 * math.pi / 36))) % 36
            check = cell.landing_check(np.asarray(hm.height))
            verdict = check(rot, row, col) if check else None
            out = cell.execute(Action("grasp", rot, row, col, 0.0), hm)
            rows.append((verdict, out.grasp_success, round(out.position[2], 3),
                         out.grasp_opening and round(out.grasp_opening, 3)))
        print(place, jaw, rows, flush=True)
