"""The Hydra schema of every app: each room's config dataclass, registered in the ConfigStore.

``register()`` stores a structured schema per app (``train_schema``, ``eval_schema``,
``demo_schema``, ``bench_schema``) and one per robot backend (``schema/robot/sim``,
``schema/robot/real``). The app configs in ``pushgrasp/conf`` put their schema first in their
defaults list, and pick the robot's schema by interpolating the robot choice::

    defaults:
      - train_schema
      - schema/robot@robot: ${robot}
      - robot: sim

so every yaml value and every command-line override is merged into a typed dataclass: an unknown
key or a value of the wrong type fails at start-up, before anything runs, with Hydra's message
naming the key (``Could not override 'robot.foo'``, ``Error merging override iterations=abc``).
Each app then turns its composed ``DictConfig`` into its schema's dataclass once, at its entry
(:func:`typed`: ``eval_config``, ``train_config``), and passes only typed configs on: no module
below the apps takes a ``DictConfig``. Checks that a type cannot express (a range, a file that
must exist) run in that conversion, in the sections' ``__post_init__`` and ``validate``, and
name the key too.

The configs are found with ``config_path="pkg://pushgrasp.conf"`` (``CONFIG_MODULE``), which
works for editable and wheel installs alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, TypeAlias, TypeVar

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.distributed.config import LearnerConfig, RayConfig
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.learning.config import (
    AblationConfig,
    AgentConfig,
    ModelConfig,
    ReplayConfig,
    TrainerConfig,
)
from pushgrasp.perception.config import PerceptionConfig
from pushgrasp.workcell import WorkcellConfig

CONFIG_MODULE = "pushgrasp.conf"
CONFIG_PATH = "pkg://pushgrasp.conf"

ROBOT_SCHEMAS: dict[str, type] = {"sim": SimConfig, "real": RealConfig, "twin": TwinConfig}
# the typed ``robot`` section of an app config (the schema says Any: OmegaConf has no unions of
# dataclasses; the schema/robot interpolation picks one)
RobotConfig: TypeAlias = SimConfig | RealConfig | TwinConfig


SCENARIO_SHAPE_SETS = ("blocks", "novel", "heldout", "toys", "mixed")  # hal.sim.shapes.SHAPE_SETS


class ScenarioKind(Enum):
    random = "random"  # drop n_objects random training blocks (seeded per run)
    testcase = "testcase"  # load a test-case file
    testcase_dir = "testcase_dir"  # every *.txt of a directory, one scenario each (evaluation)


@dataclass
class ScenarioConfig:
    """Where a run starts from: the hydra group ``scenario`` (``conf/scenario/*.yaml``)."""

    name: str = MISSING  # the name reports use, e.g. "challenging/00"
    kind: ScenarioKind = ScenarioKind.random
    n_objects: int = 10  # random: training blocks dropped per run
    # testcase: a shipped case ("challenging/00", "novel/01") or a path to a test-case file
    testcase: str | None = None
    # testcase_dir: a folder of test-case files (scenario=vpg: VPG's simulation/test-cases)
    testcase_dir: str | None = None
    # random: the library shape set dropped, blocks (training, VPG's) | novel (Table 4's
    # shapes) | heldout (novel shapes in no test case, for choosing settings) | toys (training
    # shapes other than blocks: square containers, profiles, a rod, a disc) | mixed (blocks and
    # toys, half each); and their
    # orientations, random (uniform, as VPG drops blocks) | resting (upright, random yaw)
    shapes: str = "blocks"
    orientation: str = "random"
    # random, a training option (0: VPG's drop): this share of the objects starts with its
    # centre within border_band m of the workspace edge, where evaluation loses objects
    border_share: float = 0.0
    border_band: float = 0.03
    # random, a training option (drop: VPG's): packed places the objects in clusters of one
    # block shape packed 2 mm apart, grids of 1 x 1 to 3 x 3 (a scene that calls for pushes)
    layout: str = "drop"

    def __post_init__(self) -> None:
        if self.kind == ScenarioKind.random and self.n_objects < 1:
            raise ValueError(f"scenario.n_objects must be >= 1 for a random scenario, got "
                             f"{self.n_objects}")
        if self.shapes not in SCENARIO_SHAPE_SETS:
            raise ValueError(f"scenario.shapes must be one of {'|'.join(SCENARIO_SHAPE_SETS)}, "
                             f"got {self.shapes!r}")
        from pushgrasp.hal.sim.samplers import BorderDrop

        try:  # the border drop's own checks, named as the scenario's options
            BorderDrop(1, border_share=self.border_share, border_band=self.border_band)
        except ValueError as exc:
            raise ValueError(f"scenario.{exc}") from None
        if self.layout not in ("drop", "packed"):
            raise ValueError(f"scenario.layout must be drop|packed, got {self.layout!r}")
        if self.layout == "packed" and (self.shapes != "blocks" or self.border_share
                                        or self.orientation != "random"):
            raise ValueError("scenario.layout=packed packs blocks at their resting poses: "
                             "leave scenario.shapes=blocks, scenario.orientation=random and "
                             "scenario.border_share=0")
        if self.orientation not in ("random", "resting"):
            raise ValueError(f"scenario.orientation must be random|resting, got "
                             f"{self.orientation!r}")
        if self.kind == ScenarioKind.testcase and not self.testcase:
            raise ValueError(f"scenario {self.name!r} loads a test case: set scenario.testcase "
                             f"to a shipped case name or a test-case file path")
        if self.kind == ScenarioKind.testcase_dir and not self.testcase_dir:
            raise ValueError(f"scenario {self.name!r} evaluates a folder of test cases: set "
                             f"scenario.testcase_dir=<dir> (e.g. VPG's simulation/test-cases)")


@dataclass
class LoggerConfig:
    """``logger:``: extra views of a run's logs (the JSONL logs are always written)."""

    # TensorBoard event files under <run dir>/tb (apps.tensorboard; pip install
    # 'pushgrasp[tensorboard]')
    tensorboard: bool = False
    qmap_images: bool = False  # evaluation: the Q map of each run's first decision as an image


@dataclass
class TrainAppConfig:
    """``pushgrasp-train`` (``conf/train.yaml``)."""

    robot: Any = MISSING  # SimConfig | RealConfig, by the schema/robot interpolation
    model: ModelConfig = MISSING
    ablation: AblationConfig = MISSING
    scenario: ScenarioConfig = MISSING
    agent: AgentConfig = field(default_factory=AgentConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
    primitives: PrimitiveConfig = MISSING
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    workcell: WorkcellConfig = field(default_factory=WorkcellConfig)
    ray: RayConfig = field(default_factory=RayConfig)  # trainer.actors > 0: where Ray runs
    learner: LearnerConfig = field(default_factory=LearnerConfig)  # trainer.actors > 0 only
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    iterations: int = 3000  # the paper's training length (section 3.4.6)
    seed: int = 0
    resume: bool = False  # continue the run in run_dir (default: the latest under runs/train)
    run_dir: str | None = None  # null: hydra's output directory
    plot_every: int = 25  # iterations between refreshes of the learning-curve PNG
    plot_window: int = 200  # grasp attempts in the moving window of the curves
    progress: bool = True  # tqdm progress bar
    verbose: bool = False  # a user's mistake shows its traceback too


# agent.* selection rules an evaluation may set (null there: the checkpoint's own setting)
SELECTION_RULES = ("edge_first_pixels", "edge_first_bonus", "no_change_skip_pixels")


# the keys a preset (conf/preset) governs: an override of one of them is named in the report
PRESET_KEYS = ("checkpoint", "primitives", "workcell", *SELECTION_RULES, "learn_online",
               "online_learning_rate", "max_failures")


@dataclass
class PresetConfig:
    """The named evaluation configuration (the hydra group ``preset``, ``conf/preset/*.yaml``)."""

    name: str = MISSING  # paper | recommended
    chosen_on: str = ""  # what the preset's settings were chosen on


@dataclass
class EvalAppConfig:
    """``pushgrasp-eval`` (``conf/eval.yaml``)."""

    robot: Any = MISSING
    model: ModelConfig = MISSING
    primitives: PrimitiveConfig = MISSING
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    workcell: WorkcellConfig = field(default_factory=WorkcellConfig)
    # a training checkpoint (a .pt file or a run directory) or a policy file; null: the shipped
    # policy (pushgrasp/models, see pushgrasp.learning.policy_file)
    checkpoint: str | None = None
    # the scenario group, when chosen (scenario=file scenario.testcase=...), replaces `scenarios`
    scenario: ScenarioConfig | None = None
    scenarios: list[str] = field(default_factory=lambda: [
        "random26", "challenging/00", "challenging/01", "challenging/02",
        "novel/00", "novel/01", "novel/02"])
    runs: int = 30  # runs per scenario (VPG)
    seed: int = 0
    max_failures: int = 10  # the clearance rule: a run ends after more than this many failures
    max_actions: int = 100  # safety cap per run (counted as not completed)
    # per-run seeded jitter of a test case (the simulator is deterministic): m in x, y; rad yaw
    testcase_jitter_position: float = 0.001
    testcase_jitter_yaw: float = 0.0175
    model_from_checkpoint: bool = True  # use the model section of the checkpoint's run config
    # VPG's test protocol: one SGD step per executed action during a run, the trained weights
    # restored at every run's start (apps.policy.OnlineLearningPolicy); false: a frozen policy
    learn_online: bool = True
    online_learning_rate: float = 1.0e-4  # VPG's (and the paper's) training rate
    # the selection rule agent.edge_first_pixels / edge_first_bonus (learning.selection.
    # edge_first) for this evaluation; null: the checkpoint's own setting
    edge_first_pixels: int | None = None
    edge_first_bonus: float | None = None
    # agent.no_change_skip_pixels (learning.selection.no_repeat); null: the checkpoint's
    no_change_skip_pixels: int | None = None
    qmap_pngs: int = 2  # Q-map heatmaps saved per scenario (first actions of the first run)
    video: bool = False  # MP4 of the first run of each scenario
    output_dir: str | None = None  # null: hydra's output directory
    progress: bool = True
    verbose: bool = False  # a user's mistake shows its traceback too
    workers: int = 0  # 0: one process; N > 0: the runs spread over N Ray workers
    ray: RayConfig = field(default_factory=RayConfig)  # workers > 0: where Ray runs
    preset: PresetConfig = MISSING  # set by the preset group (default: recommended)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


@dataclass
class DemoAppConfig:
    """``python -m pushgrasp.apps.demo`` (``conf/demo.yaml``): the shipped policy evaluated, then
    a brief training run (``iterations``; 0 skips it)."""

    iterations: int = 60
    scenarios: list[str] = field(default_factory=lambda: ["challenging/00"])
    runs: int = 2
    max_actions: int = 30
    seed: int = 0
    train_overrides: list[str] = field(default_factory=list)
    eval_overrides: list[str] = field(default_factory=list)
    output_dir: str | None = None
    verbose: bool = False  # a user's mistake shows its traceback too


@dataclass
class BenchAppConfig:
    """``pushgrasp-bench`` (``conf/bench.yaml``)."""

    # kinematics | sim | control | perception | learning | distributed | real | all
    suite: str = "all"
    quick: bool = False  # fewer repetitions, for a smoke run
    output: str = "bench.json"
    verbose: bool = False  # a user's mistake shows its traceback too


def register() -> None:
    """Store every schema in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainAppConfig)
    cs.store(name="eval_schema", node=EvalAppConfig)
    cs.store(name="demo_schema", node=DemoAppConfig)
    cs.store(name="bench_schema", node=BenchAppConfig)
    for name, schema in ROBOT_SCHEMAS.items():
        cs.store(group="schema/robot", name=name, node=schema)


def flat_keys(value: Any, prefix: str = "") -> dict[str, Any]:
    """A nested dict's leaves as ``{"dotted.path": value}``."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(flat_keys(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: value}


def changed_leaves(given: dict[str, Any], default: dict[str, Any]) -> dict[str, Any]:
    """The leaves of nested dict ``given`` (dotted paths, :func:`flat_keys`) whose value differs
    from ``default``'s or that ``default`` lacks: what a report names as changed."""
    base = flat_keys(default)
    return {k: v for k, v in flat_keys(given).items() if base.get(k, object()) != v}


def plain(obj: Any) -> Any:
    """A config dataclass (or value) as plain dicts, lists and enum names: what reports and
    run logs write."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: Any = OmegaConf.to_container(OmegaConf.structured(obj), resolve=True,
                                          enum_to_str=True)
        return out
    return obj


def robot_changed(robot: RobotConfig) -> dict[str, Any]:
    """The keys of the typed ``robot`` section of an app config whose value differs from its
    backend's shipped preset (``conf/robot/sim.yaml`` or ``real.yaml`` over its schema): what a
    report must name beside the primitives for the run to be reproduced."""
    from importlib import resources

    backend = backend_of(robot)
    text = resources.files(CONFIG_MODULE).joinpath("robot", f"{backend}.yaml").read_text()
    preset = OmegaConf.merge(OmegaConf.structured(ROBOT_SCHEMAS[backend]),
                             OmegaConf.create(text))
    shipped = OmegaConf.to_container(preset, resolve=True, enum_to_str=True)
    if not isinstance(shipped, dict):
        raise TypeError(f"conf/robot/{backend}.yaml must hold a mapping")
    return changed_leaves(plain(robot), {str(k): v for k, v in shipped.items()})


def evaluation_settings_changed(cfg: EvalAppConfig) -> dict[str, Any]:
    """The selection rules an evaluation gives (``SELECTION_RULES``, not null) and
    its ``workcell.*`` keys that differ from the defaults: what a report must name, beside the
    robot and the primitives, for the run to be reproduced."""
    out = {k: getattr(cfg, k) for k in SELECTION_RULES if getattr(cfg, k) is not None}
    changed = changed_leaves(plain(cfg.workcell), plain(WorkcellConfig()))
    out.update({f"workcell.{k}": v for k, v in changed.items()})
    return out


def backend_of(robot: RobotConfig) -> str:
    """``"sim"``, ``"real"`` or ``"twin"``: the backend of a typed ``robot`` section."""
    for name, schema in ROBOT_SCHEMAS.items():
        if type(robot) is schema:
            return name
    raise ValueError(f"robot config of type {type(robot).__name__} matches no robot schema "
                     f"{list(ROBOT_SCHEMAS)}")


def robot_backend(cfg: DictConfig) -> str:
    """``"sim"``, ``"real"`` or ``"twin"``: which robot schema the composed ``cfg.robot`` was
    merged into."""
    typ = OmegaConf.get_type(cfg, "robot")
    for name, schema in ROBOT_SCHEMAS.items():
        if typ is schema:
            return name
    raise ValueError(f"robot config of type {typ} matches no robot schema {list(ROBOT_SCHEMAS)}")


def section(node: Any, key: str) -> Any:
    """One section of a composed config as its dataclass (``__post_init__`` and ``validate``
    run), a list as a list, a value as itself; a failed check names the section."""
    try:
        obj: Any = OmegaConf.to_object(node) if OmegaConf.is_config(node) else node
        if hasattr(obj, "validate"):
            obj.validate()
        return obj
    except (ValueError, TypeError) as exc:
        raise ValueError(f"config section {key!r} is invalid: {exc}") from exc


def to_objects(cfg: DictConfig, *keys: str) -> dict[str, Any]:
    """Instantiate the dataclasses of ``keys`` (running their validation), keyed by name."""
    out = {}
    for key in keys:
        node = OmegaConf.select(cfg, key)
        out[key] = None if node is None else section(node, key)
    return out


AppConfig = TypeVar("AppConfig")


def typed(cfg: DictConfig, schema: type[AppConfig]) -> AppConfig:
    """The composed config of an app as its schema's dataclass (``TrainAppConfig``, ...), each
    section converted and validated by :func:`to_objects`: what the app passes on."""
    if not dataclasses.is_dataclass(schema):
        raise TypeError(f"{schema!r} is not a config dataclass")
    names = [f.name for f in dataclasses.fields(schema) if f.init]
    return schema(**to_objects(cfg, *names))


def eval_config(cfg: DictConfig) -> EvalAppConfig:
    """The composed ``pushgrasp-eval`` config, typed (:func:`typed`)."""
    return typed(cfg, EvalAppConfig)


def train_config(cfg: DictConfig) -> TrainAppConfig:
    """The composed ``pushgrasp-train`` config, typed (:func:`typed`)."""
    return typed(cfg, TrainAppConfig)
