"""twin_camera_diff.py [RUNS]: the twin's SDK camera path against SimCamera on the same state.

At the start of runs 0..RUNS-1 of challenging/02 (seed [0, run], preset=paper, robot=twin), one
MuJoCo state is seen twice: through SimCamera's float render (what robot=sim sees) and through
the twin's RealSense software_device and RealSenseCamera (Z16, rs.align), at the stock depth
units (1 mm) and at 0.1 mm. Prints, averaged over the states: the share of image pixels the
aligned depth leaves empty, the heightmap cells no point reached (of 224 x 224), the height
difference on objects (cells above 2 cm, mean and 99th percentile) and the cells that differ by
more than 2 mm and 1 cm, after the heightmap's hole filling (border_min).
Example: python docs/results/scripts/twin_camera_diff.py 10"""
import sys

import numpy as np
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, build_world, load_scenario
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import start_run
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.twin.camera import TwinCamera
from pushgrasp.perception.heightmap import heightmaps

register()
runs = int(sys.argv[1]) if len(sys.argv) > 1 else 10
with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
    cfg = compose("eval", overrides=["robot=twin", "preset=paper", "robot.time_scale=4",
                                     "robot.confirm_unlock=true"])
twin = build_world(cfg, 0)
cell = build_workcell(cfg, load_scenario("challenging/02"), 0, world=twin)
cell.connect()
case = list(cell.testcase)
render = twin.twin_camera.source  # SimCamera renders of the twin's state copy
fine_device = TwinCamera(render, clock=twin.twin_camera.clock, depth_units=0.0001)
fine = RealSenseCamera(twin.camera.cfg, T_base_cam=twin.camera.pose, frame_source=fine_device)
fine.connect()
stats: dict[str, list] = {"1 mm": [], "0.1 mm": []}
for run in range(runs):
    start_run(cfg, cell, case, np.random.default_rng([0, run]))
    truth = render.read()
    hs = heightmaps(truth, cell.view, fill="border_min")
    on_objects = hs.height > 0.02
    for name, camera in (("1 mm", twin.camera), ("0.1 mm", fine)):
        frame = camera.read()
        h = heightmaps(frame, cell.view, fill="border_min")
        d = np.abs(h.height - hs.height)
        stats[name].append(((frame.depth == 0).mean() - (truth.depth == 0).mean(),
                            (~h.valid).sum(), (~hs.valid).sum(), d[on_objects].mean() * 1e3,
                            np.percentile(d[on_objects], 99) * 1e3, (d > 0.002).sum(),
                            (d > 0.01).sum()))
for name, rows in stats.items():
    a = np.array(rows).mean(axis=0)
    print(f"depth units {name}: aligned depth empty on {100 * a[0]:.2f} % of the pixels; "
          f"heightmap cells unobserved {a[1]:.0f} (SimCamera {a[2]:.0f}); on objects |dh| mean "
          f"{a[3]:.3f} mm, p99 {a[4]:.3f} mm; cells |dh| > 2 mm {a[5]:.1f}, > 1 cm {a[6]:.1f} "
          f"(mean of {runs} start states)")
fine.disconnect()
fine_device.close()
cell.disconnect()
