"""Every app config composes with each option of each group; bad overrides fail naming the key."""

import dataclasses
from importlib import resources
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

import pushgrasp.apps.calibrate  # noqa: F401  (registers calibrate_schema)
from pushgrasp.apps.build import available_scenarios, load_scenario
from pushgrasp.apps.config import (
    CONFIG_MODULE,
    ScenarioConfig,
    ScenarioKind,
    register,
    robot_backend,
    to_objects,
)
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.learning.config import AblationConfig, ModelConfig
from pushgrasp.workcell import WorkcellConfig

register()

APPS_WITH_GROUPS = {"train": ("robot", "primitives", "model", "ablation", "scenario"),
                    "eval": ("robot", "primitives", "model", "scenario"),
                    "calibrate": ("robot",)}
APP_OVERRIDES = {"eval": ["checkpoint=some.pt"]}


def options(group: str) -> list[str]:
    """Every option of a config group, from the files on disk (e.g. "challenging/00")."""
    root = Path(str(resources.files(CONFIG_MODULE).joinpath(group)))
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.yaml"))


@pytest.fixture(scope="module")
def hydra_ctx():
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        yield


def _compose(app, overrides=()):
    return compose(app, overrides=[*APP_OVERRIDES.get(app, []), *overrides])


def test_groups_have_the_issue_options():
    assert set(options("robot")) >= {"sim", "real"}
    assert "default" in options("primitives")
    assert set(options("model")) >= {"paper", "light"}
    assert set(options("ablation")) >= {"full", "grasp_only", "no_push_reward",
                                        "sgd_no_momentum"}
    assert set(options("scenario")) == {"train", "random26", "file", "vpg", "challenging/00",
                                        "challenging/01", "challenging/02", "novel/00",
                                        "novel/01", "novel/02", "packed/00", "packed/01",
                                        "packed/02", "heldout_novel"}
    assert available_scenarios() == options("scenario")


@pytest.mark.parametrize("app", sorted(APPS_WITH_GROUPS))
def test_every_group_option_composes(hydra_ctx, app):
    for group in APPS_WITH_GROUPS[app]:
        for option in options(group):
            extra = {"file": ["scenario.testcase=/tmp/case.txt"],
                     "vpg": ["scenario.testcase_dir=/tmp/cases"]}.get(option, [])
            cfg = _compose(app, [f"{group}={option}", *extra])
            backend = option if group == "robot" else "sim"
            schema = {"sim": SimConfig, "real": RealConfig, "twin": TwinConfig}[backend]
            assert isinstance(to_objects(cfg, "robot")["robot"], schema)
            assert robot_backend(cfg) == backend
            if app == "calibrate":
                continue
            objs = to_objects(cfg, "model", "workcell", "perception", "primitives")
            assert isinstance(objs["model"], ModelConfig)
            assert isinstance(objs["workcell"], WorkcellConfig)
            assert isinstance(objs["primitives"], PrimitiveConfig)
            if group == "scenario":
                sc = to_objects(cfg, "scenario")["scenario"]
                assert isinstance(sc, ScenarioConfig) and sc.name == option
            if group == "ablation":
                ab = to_objects(cfg, "ablation")["ablation"]
                assert isinstance(ab, AblationConfig) and ab.name == option


def test_train_defaults_follow_the_paper(hydra_ctx):
    cfg = _compose("train")
    assert cfg.iterations == 3000 and cfg.trainer.iterations == 3000
    assert cfg.model.trunk == "densenet121" and cfg.scenario.n_objects == 10
    assert cfg.agent.gamma == 0.5 and cfg.agent.epsilon_start == 0.5
    ev = _compose("eval")
    assert ev.runs == 30 and ev.max_failures == 10 and ev.scenario is None
    assert set(ev.scenarios) <= set(options("scenario"))
    demo = compose("demo")
    assert demo.iterations > 0
    bench = compose("bench")
    assert bench.suite == "all"


@pytest.mark.parametrize("app,override,key", [
    ("train", "iterations=many", "iterations"),
    ("train", "not_a_key=1", "not_a_key"),
    ("train", "robot.physics.timestep=fast", "robot.physics.timestep"),
    ("train", "robot.no_such=1", "robot.no_such"),
    ("train", "model.trunk_stride=x", "model.trunk_stride"),
    ("train", "scenario.kind=shuffled", "scenario.kind"),
    ("train", "workcell.push_finger_width=wide", "workcell.push_finger_width"),
    ("train", "agent.gammma=0.9", "agent.gammma"),
    ("eval", "runs=thirty", "runs"),
    ("eval", "robot=real robot.physics.timestep=0.1", "robot.physics.timestep"),
    ("train", "robot=mars", "robot"),
])
def test_bad_override_names_the_key(hydra_ctx, app, override, key):
    with pytest.raises(ConfigCompositionException) as err:
        _compose(app, override.split())
    text = str(err.value) + " " + str(err.value.__cause__ or "")
    assert key in text


@pytest.mark.parametrize("override,key", [
    ("robot.physics.timestep=1.0", "robot.physics.timestep"),
    ("model.trunk=resnet", "model.trunk"),
    ("agent.gamma=1.5", "agent.gamma"),
])
def test_bad_value_fails_at_start_up_naming_the_key(hydra_ctx, override, key):
    cfg = _compose("train", [override])  # composes (right type), fails when validated
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        to_objects(cfg, "robot", "model", "agent")


def test_scenarios_load_by_name():
    s = load_scenario("challenging/01")
    assert s.kind == ScenarioKind.testcase and s.testcase == "challenging/01"
    assert load_scenario("random26").n_objects == 26
    with pytest.raises(ValueError, match="unknown scenario"):
        load_scenario("challenging/07")
    with pytest.raises(ValueError, match="scenario.testcase"):
        ScenarioConfig(name="x", kind=ScenarioKind.testcase)
    with pytest.raises(ValueError, match="scenario.testcase_dir=<dir>"):
        ScenarioConfig(name="vpg", kind=ScenarioKind.testcase_dir)


def test_vpg_scenario_evaluates_every_file_of_a_folder(hydra_ctx, tmp_path):
    from pushgrasp.apps.build import expand_scenario
    from pushgrasp.hal.sim.testcases import TestCaseError

    for stem in ("test-10-obj-01", "test-10-obj-00"):
        (tmp_path / f"{stem}.txt").write_text("4.obj 1 0 0 -0.5 0 0.026 0 0 0\n")
    (tmp_path / "README.md").write_text("not a case\n")
    cfg = _compose("eval", ["scenario=vpg", f"scenario.testcase_dir={tmp_path}"])
    rows = expand_scenario(to_objects(cfg, "scenario")["scenario"])
    assert [r.name for r in rows] == ["vpg/test-10-obj-00", "vpg/test-10-obj-01"]
    assert all(r.kind == ScenarioKind.testcase and r.testcase.startswith(str(tmp_path))
               for r in rows)
    with pytest.raises(TestCaseError, match="does not exist; set scenario.testcase_dir"):
        expand_scenario(ScenarioConfig(name="vpg", kind=ScenarioKind.testcase_dir,
                                       testcase_dir=str(tmp_path / "nope")))


def test_configs_resolve(hydra_ctx):
    cfg = _compose("train", ["model=light", "scenario=random26"])
    OmegaConf.to_container(cfg, resolve=True)


def test_landing_primitives_preset_is_the_default_with_the_finger_check(hydra_ctx):
    base = to_objects(_compose("eval", ["preset=paper"]), "primitives")["primitives"]
    landing = to_objects(_compose("eval", ["primitives=landing"]), "primitives")["primitives"]
    assert (base.grasp_opening, base.grasp_landing) == ("full", "any")  # the paper's
    assert (landing.grasp_opening, landing.grasp_landing) == ("fit", "enclosing")
    assert landing.grasp_depth == base.grasp_depth and landing.grasp_width is None


def test_landing_soft_preset_is_landing_with_a_10_newton_close(hydra_ctx):
    landing = to_objects(_compose("eval", ["primitives=landing"]), "primitives")["primitives"]
    soft = to_objects(_compose("eval", ["primitives=landing_soft"]), "primitives")["primitives"]
    assert landing.grasp_force == 40.0 and soft.grasp_force == 10.0
    assert dataclasses.replace(soft, grasp_force=40.0) == landing


def test_landing_centred_preset_is_landing_soft_with_the_centred_check(hydra_ctx):
    soft = to_objects(_compose("eval", ["primitives=landing_soft"]), "primitives")["primitives"]
    centred = to_objects(_compose("eval", ["primitives=landing_centred"]),
                         "primitives")["primitives"]
    assert (soft.grasp_landing, centred.grasp_landing) == ("enclosing", "centred")
    assert dataclasses.replace(centred, grasp_landing="enclosing") == soft
