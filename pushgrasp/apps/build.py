"""Build the workcell of an app from its typed config: ``robot=sim``, ``twin`` or ``real``.

The only place above ``hal/`` that knows which backend is in use: it reads the type of the
config's robot section (``apps.config.backend_of``), builds the devices, and hands them to
``pushgrasp.workcell.Workcell``. Everything else (learning, evaluation) sees only the workcell.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from typing import Any, Protocol

from omegaconf import OmegaConf

from pushgrasp.apps.config import (
    RobotConfig,
    ScenarioConfig,
    ScenarioKind,
    TrainAppConfig,
    backend_of,
)
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import Arm, Camera, Gripper, SceneSampler
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.perception.config import PerceptionConfig
from pushgrasp.workcell import Workcell, WorkcellConfig
from pushgrasp.workspace import Workspace


class World(Protocol):
    """The device bundle of one cell, as ``build_world`` returns it: ``SimWorld``, the twin's
    ``TwinCell`` or the real ``RealCell`` (each also has ``scene``: None on the real cell)."""

    @property
    def arm(self) -> Arm: ...

    @property
    def gripper(self) -> Gripper: ...

    @property
    def camera(self) -> Camera: ...

    @property
    def workspace(self) -> Workspace: ...


class CellConfig(Protocol):
    """What a workcell is built from: the typed sections every app config holds
    (``TrainAppConfig``, ``EvalAppConfig``)."""

    robot: Any  # RobotConfig (the schemas say Any, see apps.config.RobotConfig)
    workcell: WorkcellConfig
    primitives: PrimitiveConfig
    perception: PerceptionConfig

# called with every workcell ``build_workcell`` makes, in this process: where a measurement tool
# attaches its listeners (``Workcell.action_listeners``, ``SimWorld.motion_listeners``)
WORKCELL_HOOKS: list[Callable[[Workcell], None]] = []


def load_testcase(name_or_path: str) -> list[Any]:
    """The objects of a shipped test case (``challenging/00``) or a test-case file path."""
    from pushgrasp.hal.sim.testcases import load_testcase as load

    return list(load(name_or_path))


def expand_scenario(scenario: ScenarioConfig) -> list[ScenarioConfig]:
    """A ``testcase_dir`` scenario as one test-case scenario per ``*.txt`` of its directory,
    sorted, each named ``<scenario name>/<file stem>`` (``vpg/test-10-obj-03``); any other
    scenario as itself."""
    if scenario.kind != ScenarioKind.testcase_dir:
        return [scenario]
    from pushgrasp.hal.sim.testcases import testcase_files

    return [ScenarioConfig(name=f"{scenario.name}/{path.stem}", kind=ScenarioKind.testcase,
                           n_objects=0, testcase=str(path))
            for path in testcase_files(str(scenario.testcase_dir))]


def scenario_name(scenario: ScenarioConfig) -> str:
    """The name reports use: the scenario's, or the file's stem for ``scenario=file``."""
    if scenario.name == "file" and scenario.testcase:
        return os.path.splitext(os.path.basename(str(scenario.testcase)))[0]
    return str(scenario.name)


def build_world(robot: RobotConfig, seed: int) -> World:
    """The device bundle of the typed ``robot`` section: a ``SimWorld``, the digital twin or the
    real cell."""
    backend = backend_of(robot)
    if isinstance(robot, SimConfig):
        from pushgrasp.hal.sim import SimWorld

        return SimWorld(robot, seed=seed)
    if isinstance(robot, TwinConfig):
        from pushgrasp.hal.twin.cell import TwinCell

        try:
            return TwinCell(robot, seed=seed)
        except OSError as exc:  # a port in use: the controller's one line names it
            raise ValueError(f"robot=twin: {exc.strerror or exc} (robot.rtde_port, "
                             "robot.script_port, robot.dashboard_port; 0: OS-chosen)") from None
    from pushgrasp.hal.real import RealCell

    if not isinstance(robot, RealConfig):
        raise ValueError(f"robot={backend}: no cell is built for this backend")
    return RealCell(robot)


def scene_sampler(scenario: ScenarioConfig) -> SceneSampler:
    """The simulation's sampler of ``scenario``'s scenes (``hal.sim.samplers``): its test case,
    packed grids (``layout=packed``), a border drop (``border_share > 0``) or VPG's random
    drop, of ``n_objects`` objects of the shape set ``shapes`` (``orientation=resting``:
    upright at random yaws)."""
    from pushgrasp.hal.sim import samplers
    from pushgrasp.hal.sim.shapes import SHAPE_SETS

    if scenario.kind == ScenarioKind.testcase:
        return samplers.TestCase(tuple(load_testcase(str(scenario.testcase))),
                                 name=str(scenario.testcase))
    n, shapes = max(int(scenario.n_objects), 1), SHAPE_SETS[scenario.shapes]
    if scenario.layout == "packed":
        return samplers.PackedGrid(n, shapes=shapes)
    resting = scenario.orientation == "resting"
    if scenario.border_share:
        return samplers.BorderDrop(n, shapes=shapes, resting=resting,
                                   border_share=scenario.border_share,
                                   border_band=scenario.border_band)
    return samplers.RandomDrop(n, shapes=shapes, resting=resting)


def build_workcell(cfg: CellConfig, scenario: ScenarioConfig, seed: int,
                   world: World | None = None) -> Workcell:
    """A workcell for ``scenario`` over the robot of ``cfg`` (an existing ``world`` is reused)."""
    from pushgrasp.perception.heightmap import heightmaps

    world = world if world is not None else build_world(cfg.robot, seed)
    scene = getattr(world, "scene", None)  # the simulated scene; None on the real cell
    n_objects = max(int(scenario.n_objects), 1)
    if scenario.kind == ScenarioKind.testcase:
        if scene is None:
            raise ValueError(f"scenario {scenario.name!r} loads a test case, which needs the "
                             f"simulation (robot=sim); on the real robot arrange it by hand and "
                             f"use a random scenario")
    elif scenario.kind == ScenarioKind.testcase_dir:
        raise ValueError(f"scenario {scenario.name!r} is a folder of test cases: only "
                         f"pushgrasp-eval runs it (one row per file); train on scenario=train")
    if scenario.border_share and scene is None:
        raise ValueError(f"scenario {scenario.name!r} sets border_share={scenario.border_share}, "
                         f"which drops objects in the simulation (robot=sim); on the real robot "
                         f"place them by hand and leave scenario.border_share at 0")
    if scenario.layout != "drop" and scene is None:
        raise ValueError(f"scenario {scenario.name!r} sets layout={scenario.layout}, which "
                         f"places objects in the simulation (robot=sim); on the real robot "
                         f"pack them by hand and leave scenario.layout=drop")
    if scenario.kind == ScenarioKind.random and (scenario.shapes != "blocks"
                                                 or scenario.orientation != "random"):
        if scene is None:
            raise ValueError(f"scenario {scenario.name!r} drops {scenario.shapes} objects "
                             f"({scenario.orientation} orientations), which needs the simulation "
                             f"(robot=sim); on the real robot spread the objects by hand with "
                             f"scenario.shapes=blocks scenario.orientation=random")
    fill = cfg.perception.heightmap.fill
    cell = Workcell(world.arm, world.gripper, world.camera, world.workspace, cfg.primitives,
                    cfg.workcell, scene=scene,
                    sampler=scene_sampler(scenario) if scene is not None else None,
                    n_objects=n_objects, seed=seed,
                    heightmap_fn=functools.partial(heightmaps, fill=fill),
                    manual_reset=input if backend_of(cfg.robot) == "real" else None)
    for hook in WORKCELL_HOOKS:
        hook(cell)
    return cell


def load_scenario(name: str) -> ScenarioConfig:
    """A scenario of the ``scenario`` group by name (``random26``, ``novel/01``), validated."""
    from importlib import resources

    path = resources.files("pushgrasp.conf").joinpath("scenario", *f"{name}.yaml".split("/"))
    if not path.is_file():
        raise ValueError(f"unknown scenario {name!r}: no conf/scenario/{name}.yaml (choose one of "
                         f"{sorted(available_scenarios())})")
    node = OmegaConf.merge(OmegaConf.structured(ScenarioConfig),
                           OmegaConf.create(path.read_text()))
    scenario = OmegaConf.to_object(node)
    if not isinstance(scenario, ScenarioConfig):
        raise TypeError(f"conf/scenario/{name}.yaml gave {type(scenario).__name__}, not a "
                        f"ScenarioConfig")
    return scenario


def available_scenarios() -> list[str]:
    """Names of every option of the ``scenario`` group."""
    from pushgrasp.apps.cli import group_options

    return group_options("scenario")


def workcell_factory(cfg: TrainAppConfig) -> functools.partial:
    """A picklable ``seed -> Workcell`` for the scenario of ``cfg`` (for Ray actors, which build
    their own workcell in their own process)."""
    if backend_of(cfg.robot) != "sim":
        raise ValueError("trainer.actors > 0 simulates one workcell per actor: it needs "
                         "robot=sim (train a real robot with trainer.actors=0)")
    return functools.partial(_workcell_for_seed, cfg)


def _workcell_for_seed(cfg: TrainAppConfig, seed: int) -> Workcell:
    return build_workcell(cfg, cfg.scenario, seed)
