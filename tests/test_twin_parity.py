"""Where the twin's grasps could differ from the simulation's for reasons of the twin's own making.

- A table rebuilt after a grasp that closed on nothing: the next grasp must close the fingers
  (the RG2 follows tool output 0's level; the oracle is MuJoCo's cube, lifted out of the scene).
- The RG2 adapter's waits (its timeout, after which a grasp lifts whatever the fingers hold,
  and its settle time) count the twin's time, as the controller's clock runs ``time_scale``
  times faster than the adapter's wall clock.
"""

from __future__ import annotations

import pytest

from pushgrasp.apps.eval import Decision, run_episode
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.fake.interpreter import TOOL_OUTPUT_BIT
from pushgrasp.hal.real.config import CameraConfig, RealConfig
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.sim.samplers import TestCase
from pushgrasp.hal.twin.cell import TwinCell
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.workcell import Action, Workcell

pytestmark = pytest.mark.usefixtures("no_leaked_threads")

CUBE_XY = (-0.5, 0.0)
CUBE = [ObjectSpec("cube", (0.9, 0.3, 0.2), (*CUBE_XY, 0.026))]
TIME_SCALE = 4.0


@pytest.fixture
def twin():
    real = RealConfig(host="127.0.0.1", camera=CameraConfig(pose_file="", warmup_frames=1))
    cell = TwinCell(TwinConfig(time_scale=TIME_SCALE, confirm_unlock=True, real=real), seed=0)
    wc = Workcell.from_world(cell, PrimitiveConfig(), sampler=TestCase(CUBE), n_objects=1)
    wc.connect()
    yield cell, wc
    wc.disconnect()
    cell.close()


def grasp_at(wc: Workcell, xy) -> dict:
    row, col = wc.view.xy_to_pixel(*xy)
    rows, _ = run_episode(wc, lambda hm: Decision(Action("grasp", 0, row, col, 1.0), None, None),
                          lambda a, b, e: True, 1, 10, 1)
    return rows[0]


def test_a_grasp_after_a_rebuild_that_followed_a_grasp_on_nothing_closes_the_fingers(twin):
    cell, wc = twin
    wc.reset()
    missed = grasp_at(wc, (CUBE_XY[0] - 0.1, CUBE_XY[1] + 0.1))  # bare table: closes on nothing
    assert not missed["grasp_success"] and missed["removed"] == 0
    assert cell.gripper.width() < 0.005
    assert cell.controller.digital_out & 1 << TOOL_OUTPUT_BIT  # left at the closing level
    wc.reset()  # the table rebuilt, the fingers open
    with cell.controller.lock:
        assert cell.world.finger_width > 0.1
    assert not cell.controller.digital_out & 1 << TOOL_OUTPUT_BIT
    wc.reset()
    held = grasp_at(wc, CUBE_XY)
    assert held["grasp_success"]
    assert held["removed"] == 1 and held["objects_left"] == 0  # MuJoCo's cube was lifted


def test_the_rg2_adapters_waits_count_the_twins_time(twin):
    cell, _ = twin
    stock = RealConfig().gripper
    assert cell.gripper.gcfg.timeout * TIME_SCALE == pytest.approx(stock.timeout)
    assert cell.gripper.gcfg.settle_time * TIME_SCALE == pytest.approx(stock.settle_time)
