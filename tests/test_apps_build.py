"""The apps build the workcell from config alone: robot=sim or robot=real, random or test case."""

import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, load_scenario, scenario_name
from pushgrasp.apps.config import CONFIG_MODULE, ScenarioConfig, ScenarioKind, register
from pushgrasp.hal.real import RG2Gripper, UR5Arm
from pushgrasp.hal.sim import SimWorld

register()


@pytest.fixture(scope="module")
def cfgs():
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        yield {"sim": compose("eval", overrides=["checkpoint=x"]),
               "real": compose("eval", overrides=["checkpoint=x", "robot=real"])}


def test_real_robot_is_a_config_change(cfgs):
    cell = build_workcell(cfgs["real"], load_scenario("random26"), seed=0)
    assert isinstance(cell.arm, UR5Arm) and isinstance(cell.gripper, RG2Gripper)
    assert cell.scene is None and cell.objects_left() is None and cell.n_objects == 26
    assert not cell.arm.is_connected  # nothing is contacted until the app connects
    with pytest.raises(ValueError, match="robot=sim"):
        build_workcell(cfgs["real"], load_scenario("challenging/00"), seed=0)


def test_sim_test_case_workcell(cfgs):
    cell = build_workcell(cfgs["sim"], load_scenario("novel/00"), seed=0)
    assert cell.scene is not None and len(cell.testcase) == 8
    world = SimWorld(seed=1)
    other = build_workcell(cfgs["sim"], load_scenario("train"), seed=0, world=world)
    assert other.scene is world.scene and other.testcase is None and other.n_objects == 10


def test_scenario_names():
    f = ScenarioConfig(name="file", kind=ScenarioKind.testcase, testcase="/x/my_case.txt")
    assert scenario_name(f) == "my_case"
    assert scenario_name(load_scenario("novel/02")) == "novel/02"
