"""SimConfig mirrors conf/robot/sim.yaml; bad values are refused with the field's name."""

import dataclasses
from importlib import resources

import pytest
import yaml
from omegaconf import OmegaConf

from pushgrasp.hal.sim.config import ArmConfig, SimConfig


def _yaml() -> dict:
    path = resources.files("pushgrasp.conf").joinpath("robot", "sim.yaml")
    return yaml.safe_load(path.read_text())


def test_yaml_mirrors_the_dataclass_exactly():
    assert _yaml() == dataclasses.asdict(SimConfig())


def test_yaml_merges_into_the_structured_schema_and_builds_the_dataclass():
    node = OmegaConf.merge(OmegaConf.structured(SimConfig), OmegaConf.create(_yaml()))
    cfg = OmegaConf.to_object(node)
    assert isinstance(cfg, SimConfig) and cfg.camera.fy == 615.0
    with pytest.raises(Exception, match="bogus"):
        OmegaConf.merge(OmegaConf.structured(SimConfig), {"camera": {"bogus": 1}})


@pytest.mark.parametrize("section, field, value, match", [
    ("physics", "timestep", 0.0, "timestep"),
    ("physics", "integrator", "rk4", "integrator"),
    ("arm", "controller", "magic", "controller"),
    ("arm", "home_q", [0.0, 1.0], "home_q"),
    ("gripper", "default_force", 80.0, "force"),
    ("camera", "look_at", [-0.55, 0.0, 0.80], "look_at"),
    ("camera", "depth_noise_std", -1.0, "depth_noise_std"),
])
def test_bad_values_name_the_field(section, field, value, match):
    cfg = SimConfig()
    setattr(getattr(cfg, section), field, value)
    with pytest.raises(ValueError, match=match):
        if field == "look_at":
            from pushgrasp.hal.sim.model import camera_axes

            camera_axes(cfg)
        else:
            SimConfig(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)})


def test_the_contact_stop_has_the_real_arms_key():
    """One key for both backends, ``robot.contact_stop_force``, top-level as on the real arm;
    the simulation's arm section no longer has one (the apps name the new key for the old)."""
    from pushgrasp.hal.real.config import RealConfig

    fields = {f.name for f in dataclasses.fields(SimConfig)}
    assert "contact_stop_force" in fields and "contact_stop_force" in {
        f.name for f in dataclasses.fields(RealConfig)}
    assert "contact_stop_force" not in {f.name for f in dataclasses.fields(ArmConfig)}
    assert SimConfig(contact_stop_force=150.0).contact_stop_force == 150.0
    with pytest.raises(ValueError, match=r"robot\.contact_stop_force must be >= 0"):
        SimConfig(contact_stop_force=-5.0)


def test_world_refuses_a_foreign_config_object():
    from pushgrasp.hal.sim import SimWorld

    with pytest.raises(TypeError, match="SimConfig"):
        SimWorld({"camera": {}}, seed=0)
