"""Each app types its composed ``DictConfig`` once, at its entry; nothing below takes one.

Read from the source with ``ast``: no module outside ``apps/`` (and the bench app's entry)
imports ``omegaconf``; a parameter annotated ``DictConfig`` stands only in the entry functions
and the config layer named here; and the apps' helpers annotate their config parameters with
the typed dataclasses. The composed configs themselves type into their schema's dataclasses.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pushgrasp"

# modules that meet Hydra's composed config: the apps, and the bench app's entry point
OMEGACONF_MODULES = ("apps/", "bench/app.py")
# (module, function): where a parameter may be a DictConfig. The config layer turns it into
# dataclasses; an entry function types it first thing; the resume steps of pushgrasp-train merge
# the saved config.yaml with the command line before the run's config is typed
DICTCONFIG_FUNCTIONS = {
    ("apps/config.py", "robot_backend"), ("apps/config.py", "to_objects"),
    ("apps/config.py", "typed"), ("apps/config.py", "eval_config"),
    ("apps/config.py", "train_config"),
    ("apps/cli.py", "reject_unknown_keys"), ("apps/cli.py", "checked"), ("apps/cli.py", "wrap"),
    ("apps/eval.py", "run_eval"), ("apps/eval.py", "main"),
    ("apps/train.py", "run_train"), ("apps/train.py", "main"),
    ("apps/train.py", "resumed_config"), ("apps/train.py", "write_run_config"),
    ("apps/train.py", "_leaves"), ("apps/train.py", "_brief"),
    ("apps/calibrate.py", "calibrate_config"), ("apps/calibrate.py", "main"),
    ("apps/demo.py", "main"), ("bench/app.py", "main"),
}
# the apps' helpers and the typed config each takes
TYPED_HELPERS = {
    ("apps/build.py", "build_world"): ("robot", "RobotConfig"),
    ("apps/build.py", "build_workcell"): ("cfg", "CellConfig"),
    ("apps/build.py", "workcell_factory"): ("cfg", "TrainAppConfig"),
    ("apps/build.py", "_workcell_for_seed"): ("cfg", "TrainAppConfig"),
    ("apps/eval.py", "evaluate"): ("cfg", "EvalAppConfig"),
    ("apps/eval.py", "evaluate_run"): ("cfg", "EvalAppConfig"),
    ("apps/eval.py", "start_run"): ("cfg", "EvalAppConfig"),
    ("apps/eval.py", "with_shipped_policy"): ("cfg", "EvalAppConfig"),
    ("apps/eval.py", "merged_model_config"): ("cfg", "EvalAppConfig"),
    ("apps/eval.py", "announce_preset"): ("cfg", "EvalAppConfig"),
    ("apps/policy.py", "greedy_policy"): ("cfg", "EvalAppConfig"),
    ("apps/policy.py", "with_selection_rule"): ("cfg", "EvalAppConfig"),
    ("apps/train.py", "learning_config"): ("cfg", "TrainAppConfig"),
    ("apps/tensorboard.py", "training_board"): ("cfg", "TrainAppConfig"),
    ("apps/calibrate.py", "run_calibration"): ("cfg", "CalibrateAppConfig"),
    ("apps/calibrate.py", "build_calibration_world"): ("cfg", "CalibrateAppConfig"),
    ("apps/demo.py", "run_demo"): ("cfg", "DemoAppConfig"),
}


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _rel(path: Path) -> str:
    return path.relative_to(PACKAGE).as_posix()


def omegaconf_imports(tree: ast.AST) -> list[int]:
    """Lines that import ``omegaconf`` (or a name from it), at any depth."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "omegaconf"
                                                 for a in node.names):
            out.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == \
                "omegaconf":
            out.append(node.lineno)
    return out


def _annotation_text(node: ast.expr | None) -> str:
    if node is None:
        return ""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value  # a string annotation
    return ast.unparse(node)


def _params(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list[ast.arg]:
    a = fn.args
    return [*a.posonlyargs, *a.args, *a.kwonlyargs,
            *([a.vararg] if a.vararg else []), *([a.kwarg] if a.kwarg else [])]


def dictconfig_parameters(tree: ast.AST) -> list[tuple[str, str, int]]:
    """(function, parameter, line) of every parameter whose annotation names DictConfig."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for arg in _params(node):
                if "DictConfig" in _annotation_text(arg.annotation):
                    out.append((node.name, arg.arg, node.lineno))
    return out


def test_no_module_below_the_apps_imports_omegaconf():
    found = {}
    for path in _modules():
        rel = _rel(path)
        if rel.startswith(OMEGACONF_MODULES):
            continue
        lines = omegaconf_imports(ast.parse(path.read_text(), str(path)))
        if lines:
            found[rel] = lines
    assert not found, f"omegaconf imported below the apps (type the config at the entry): {found}"


def test_a_dictconfig_parameter_stands_only_at_an_entry():
    found = []
    for path in _modules():
        rel = _rel(path)
        for fn, arg, line in dictconfig_parameters(ast.parse(path.read_text(), str(path))):
            if (rel, fn) not in DICTCONFIG_FUNCTIONS:
                found.append(f"{rel}:{line} {fn}({arg}: DictConfig)")
    assert not found, f"helpers that take a DictConfig (take the typed config): {found}"


@pytest.mark.parametrize(("where", "expected"), sorted(TYPED_HELPERS.items()))
def test_the_apps_helpers_take_typed_configs(where, expected):
    rel, name = where
    param, typ = expected
    tree = ast.parse((PACKAGE / rel).read_text())
    fns = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == name]
    assert fns, f"{rel} has no function {name}"
    (arg,) = [a for a in _params(fns[0]) if a.arg == param]
    assert _annotation_text(arg.annotation) == typ, (rel, name, ast.dump(arg))


def test_the_checks_find_what_they_look_for():
    """The detectors on a module that breaks both rules (a check that cannot fail is none)."""
    bad = ast.parse("def helper(cfg: 'DictConfig', n: int) -> None:\n"
                    "    from omegaconf import OmegaConf\n"
                    "def other(x: omegaconf.DictConfig | None): ...\n"
                    "import omegaconf\n")
    assert sorted(omegaconf_imports(bad)) == [2, 4]
    assert sorted(dictconfig_parameters(bad)) == [("helper", "cfg", 1), ("other", "x", 3)]
    for rel, name in DICTCONFIG_FUNCTIONS:  # the allowed entries exist (none is stale)
        tree = ast.parse((PACKAGE / rel).read_text())
        assert any(isinstance(n, ast.FunctionDef) and n.name == name for n in ast.walk(tree)), \
            (rel, name)


def test_the_composed_configs_type_into_their_schemas():
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.calibrate import CalibrateAppConfig, calibrate_config
    from pushgrasp.apps.config import (
        CONFIG_MODULE,
        BenchAppConfig,
        DemoAppConfig,
        EvalAppConfig,
        ScenarioConfig,
        TrainAppConfig,
        eval_config,
        register,
        train_config,
        typed,
    )
    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.hal.real.config import RealConfig
    from pushgrasp.hal.sim.config import SimConfig
    from pushgrasp.learning.config import ModelConfig
    from pushgrasp.perception.config import PerceptionConfig

    register()
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        ev = eval_config(compose("eval", overrides=["scenario=challenging/00", "robot=real"]))
        tr = train_config(compose("train", overrides=["model=light", "seed=4"]))
        demo = typed(compose("demo"), DemoAppConfig)
        bench = typed(compose("bench"), BenchAppConfig)
        cal = calibrate_config(compose("calibrate"))
        with pytest.raises(ValueError, match="config section 'scenario' is invalid: "
                                             "scenario.n_objects must be >= 1"):
            train_config(compose("train", overrides=["scenario.n_objects=0"]))
    assert isinstance(ev, EvalAppConfig) and isinstance(ev.robot, RealConfig)
    assert isinstance(ev.scenario, ScenarioConfig) and ev.scenario.name == "challenging/00"
    assert isinstance(ev.model, ModelConfig) and isinstance(ev.primitives, PrimitiveConfig)
    assert isinstance(ev.scenarios, list) and all(isinstance(s, str) for s in ev.scenarios)
    assert isinstance(tr, TrainAppConfig) and isinstance(tr.robot, SimConfig)
    assert tr.model.name == "light" and tr.seed == 4
    assert isinstance(tr.perception, PerceptionConfig)
    assert isinstance(demo, DemoAppConfig) and isinstance(demo.scenarios, list)
    assert isinstance(bench, BenchAppConfig) and bench.suite == "all"
    assert isinstance(cal, CalibrateAppConfig) and isinstance(cal.robot, SimConfig)
