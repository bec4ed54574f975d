"""twin_tracking.py [TIME_SCALE RATE]: how closely the twin's MuJoCo arm follows the controller.

Three grasps of an isolated cube (seed 0, cubes at three places) through UR5Arm + RG2Gripper on
robot=twin; at every controller tick of motion, the flange distance (the package's D-H FK)
between the tick's commanded joint sample and MuJoCo's joints after the tick, and the worst
joint error. Prints max and 95th percentile, the controller seconds and the wall seconds.
Example: python docs/results/scripts/twin_tracking.py 4 125"""
import sys
import time

import numpy as np

from pushgrasp.control import primitives
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.twin.cell import TwinCell
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.kinematics import dh

scale = float(sys.argv[1]) if len(sys.argv) > 1 else 4.0
rate = float(sys.argv[2]) if len(sys.argv) > 2 else 500.0
cell = TwinCell(TwinConfig(time_scale=scale, controller_rate=rate), seed=0)
flange, joint = [], []
step = cell.plant.step


def recording_step(dt, q, qd, qdd):
    step(dt, q, qd, qdd)
    if np.abs(qd).max() > 1e-6:
        q = np.asarray(q)
        flange.append(np.linalg.norm(dh.fk(q)[:3, 3] - dh.fk(cell.plant.q)[:3, 3]))
        joint.append(np.abs(q - cell.plant.q).max())


cell.plant.step = recording_step
wall0 = time.monotonic()
with cell:
    t0 = cell.controller.timestamp
    ok = 0
    for k in range(3):
        cell.scene.place([ObjectSpec("cube", (0.9, 0.3, 0.2), (-0.5 + 0.05 * k, 0.03 * k,
                                                               0.026))])
        (T,) = cell.scene.object_poses().values()
        ok += primitives.grasp(cell.arm, cell.gripper, T[0, 3], T[1, 3], T[2, 3] + 0.025, 0.0,
                               cell.workspace, PrimitiveConfig())
        cell.gripper.open()
    t1 = cell.controller.timestamp
print(f"time_scale {scale:g}, {rate:g} Hz: {ok}/3 grasps; flange error max "
      f"{max(flange) * 1e3:.2f} mm, p95 {np.percentile(flange, 95) * 1e3:.2f} mm; joint error max "
      f"{max(joint) * 1e3:.2f} mrad over {len(flange)} ticks of motion; {t1 - t0:.1f} controller s "
      f"in {time.monotonic() - wall0:.1f} wall s")
