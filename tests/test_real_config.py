"""conf/robot/real.yaml mirrors RealConfig exactly; bad values are named."""

from __future__ import annotations

import dataclasses
from importlib import resources

import pytest
from omegaconf import OmegaConf

from pushgrasp.hal.real import RealCell
from pushgrasp.hal.real.config import GripperConfig, RealConfig, SafeBoxConfig, SafetyConfig


def _yaml():
    return OmegaConf.create(resources.files("pushgrasp.conf").joinpath("robot", "real.yaml")
                            .read_text())


def test_yaml_mirrors_the_dataclass_keys_and_values():
    y = OmegaConf.to_container(_yaml())
    d = OmegaConf.to_container(OmegaConf.structured(RealConfig))
    assert y == d


def test_yaml_merges_into_the_schema_and_builds_a_cell():
    merged = OmegaConf.merge(OmegaConf.structured(RealConfig), _yaml(),
                             OmegaConf.from_dotlist(["host=10.0.0.5", "gripper.mode=urcap"]))
    cfg = OmegaConf.to_object(merged)
    assert isinstance(cfg, RealConfig) and isinstance(cfg.safety.safe_box, SafeBoxConfig)
    assert cfg.host == "10.0.0.5" and cfg.gripper.mode == "urcap"
    cell = RealCell(cfg)  # nothing opened yet
    assert cell.scene is None and cell.workspace.shape == (224, 224)
    assert not cell.arm.is_connected
    with pytest.raises(Exception, match="foo"):
        OmegaConf.merge(OmegaConf.structured(RealConfig), OmegaConf.from_dotlist(["foo=1"]))


@pytest.mark.parametrize("kw, key", [
    ({"execute_mode": "speedj"}, "robot.execute_mode"),
    ({"gripper": GripperConfig(mode="modbus")}, "robot.gripper.mode"),
    ({"gripper": GripperConfig(tool_output=3)}, "robot.gripper.tool_output"),
    ({"servo_gain": 50.0}, "robot.servo_gain"),
    ({"servo_lookahead": 0.5}, "robot.servo_lookahead"),
    ({"rtde_frequency": 0.0}, "robot.rtde_frequency"),
    ({"speed_fraction": 1.5}, "robot.speed_fraction"),
    ({"contact_stop_force": -1.0}, "robot.contact_stop_force"),
    ({"safety": SafetyConfig(safe_box=SafeBoxConfig(x_min=1.0, x_max=0.0))},
     "robot.safety.safe_box"),
    ({"safety": SafetyConfig(max_joint_velocity=-1.0)}, "robot.safety.max_joint_velocity"),
    ({"safety": SafetyConfig(tool_points=[[0.0, 0.0]])}, "robot.safety.tool_points"),
])
def test_bad_values_are_named(kw, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        RealConfig(**kw)


def test_nested_mappings_are_accepted():
    cfg = RealConfig(gripper={"mode": "urcap"}, safety={"max_tcp_velocity": 1.0})
    assert isinstance(cfg.gripper, GripperConfig) and cfg.gripper.mode == "urcap"
    assert dataclasses.is_dataclass(cfg.safety) and cfg.safety.max_tcp_velocity == 1.0
