"""The two named evaluation configurations: ``preset=recommended`` (the default) and
``preset=paper``; what each sets, how the app and its report name them, and bad presets."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from enum import Enum
from importlib import resources

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from pushgrasp.apps.config import (
    CONFIG_MODULE,
    PRESET_KEYS,
    EvalAppConfig,
    changed_leaves,
    flat_keys,
    register,
)
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.learning.config import AgentConfig
from pushgrasp.learning.policy_file import shipped_policy_path, sidecar
from pushgrasp.perception.config import PerceptionConfig
from pushgrasp.workcell import WorkcellConfig

register()
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ONE_CUBE = "cube 0.9 0.3 0.2 -0.50 0.02 0.025 0 0 0.4\n"


@pytest.fixture(scope="module")
def hydra_ctx():
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        yield


def _plain(value):
    if isinstance(value, Enum):
        return value.value
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _leaves(cfg, keys=None) -> dict:
    data = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    return flat_keys({k: v for k, v in data.items() if keys is None or k in keys})


def _eval_app(tmp_path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
               MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "pushgrasp.apps.eval", *args], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)


def test_preset_paper_equals_the_papers_defaults_key_by_key(hydra_ctx):
    """Every key of ``preset=paper`` is the schema's default, the paper's: the primitives
    (``PrimitiveConfig``), the heightmap and change detection (``WorkcellConfig``,
    ``PerceptionConfig``) and the protocol (``EvalAppConfig``); its selection rules are the
    checkpoint's, and the shipped policy's are the paper's (``AgentConfig``'s defaults)."""
    cfg = compose("eval", overrides=["preset=paper"])
    paper = {"primitives": _plain(PrimitiveConfig()), "workcell": _plain(WorkcellConfig()),
             "perception": _plain(PerceptionConfig())}
    protocol = {f.name: _plain(f.default if f.default is not dataclasses.MISSING
                               else f.default_factory())
                for f in dataclasses.fields(EvalAppConfig)
                if f.name not in ("robot", "model", "scenario", "preset", *paper)
                and (f.default is not dataclasses.MISSING
                     or f.default_factory is not dataclasses.MISSING)}
    expected = flat_keys({**paper, **protocol})
    sections = {k.split(".")[0] for k in expected}
    assert set(PRESET_KEYS) <= sections  # every key a preset governs is compared
    got = _leaves(cfg, sections)
    assert got == expected  # key by key, nothing missing, nothing extra
    with open(sidecar(shipped_policy_path())) as f:
        trained_agent = json.load(f)["config"]["agent"]
    for rule in ("edge_first_pixels", "edge_first_bonus", "no_change_skip_pixels"):
        assert cfg[rule] is None  # the checkpoint's ...
        assert trained_agent.get(rule, getattr(AgentConfig(), rule)) == \
            getattr(AgentConfig(), rule)  # ... and the shipped policy's is the paper's
    assert cfg.checkpoint is None  # the shipped weights


def test_recommended_is_the_default_and_what_the_shipped_policy_records(hydra_ctx):
    """No preset given composes ``recommended``; it equals the paper's preset with the
    overrides the shipped policy's sidecar records as its recommended evaluation, and differs
    from the paper's in exactly those four options."""
    with open(sidecar(shipped_policy_path())) as f:
        recorded = json.load(f)["recommended_evaluation"]
    default = compose("eval")
    assert default.preset.name == recorded["preset"] == "recommended"
    assert "Tables 2-4" in default.preset.chosen_on  # chosen on something else
    paper_plus = compose("eval", overrides=["preset=paper", *recorded["overrides"]])
    assert _leaves(default, PRESET_KEYS) == _leaves(paper_plus, PRESET_KEYS)
    changed = changed_leaves(_leaves(default, PRESET_KEYS),
                             _leaves(compose("eval", overrides=["preset=paper"]), PRESET_KEYS))
    assert changed == {"primitives.grasp_opening": "fit", "primitives.grasp_landing": "enclosing",
                       "primitives.grasp_force": 10.0, "edge_first_pixels": 10,
                       "workcell.view_margin_pixels": 12, "no_change_skip_pixels": 2}


@pytest.mark.parametrize("name", ["paper", "recommended"])
def test_every_key_a_preset_sets_is_one_whose_override_the_report_names(name):
    text = resources.files(CONFIG_MODULE).joinpath("preset", f"{name}.yaml").read_text()
    data = OmegaConf.to_container(OmegaConf.create(text))
    groups = {key.removeprefix("override /").strip()
              for entry in data.pop("defaults") for key in entry}
    assert set(data) - {"preset"} | groups <= set(PRESET_KEYS)


def test_eval_without_arguments_runs_the_recommended_preset_and_names_it(tmp_path):
    """The app with no setting of its own (a one-cube scenario and one short run, to be quick)
    says ``preset=recommended`` in its first line and report header, and evaluates with it."""
    (tmp_path / "case.txt").write_text(ONE_CUBE)
    out = tmp_path / "eval"
    proc = _eval_app(tmp_path, "scenario=file", "scenario.testcase=case.txt", "runs=1",
                     "max_actions=2", "qmap_pngs=0", "progress=false", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    first = proc.stdout.splitlines()[0]
    assert first.startswith("[eval] preset=recommended: ") and "overridden" not in first
    report = (out / "report.md").read_text()
    header = report.split("\n## ")[0]
    assert "- preset: `recommended` (" in header and "overriding the preset" not in header
    meta = json.loads((out / "report.json").read_text())["meta"]
    assert meta["preset"]["name"] == "recommended" and meta["preset"]["overrides"] == {}
    assert meta["primitives"]["grasp_force"] == 10.0
    assert meta["primitives"]["grasp_opening"] == "fit"
    assert meta["settings_changed"] == {"edge_first_pixels": 10, "no_change_skip_pixels": 2,
                                        "workcell.view_margin_pixels": 12}


def test_a_preset_with_an_override_against_it_runs_and_the_report_names_the_override(
        hydra_ctx, tmp_path):
    from pushgrasp.apps.eval import run_eval

    (tmp_path / "case.txt").write_text(ONE_CUBE)
    out = str(tmp_path / "eval")
    cfg = compose("eval", overrides=[
        "preset=paper", "edge_first_pixels=10", "primitives=landing", "scenario=file",
        f"scenario.testcase={tmp_path / 'case.txt'}", "runs=1", "max_actions=1", "qmap_pngs=0",
        "progress=false", f"output_dir={out}"])
    paths = run_eval(cfg, out)
    header = open(paths["markdown"]).read().split("\n## ")[0]
    assert "- preset: `paper` (the paper's primitives, selection and protocol;" in header
    line = next(ln for ln in header.splitlines() if ln.startswith("- overriding the preset: "))
    assert set(line.removeprefix("- overriding the preset: ").split(", ")) == {
        "`edge_first_pixels=10`", "`primitives.grasp_opening=fit`",
        "`primitives.grasp_landing=enclosing`"}


def test_an_unknown_preset_gets_one_line_listing_the_choices(tmp_path):
    proc = _eval_app(tmp_path, "preset=best")
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("pushgrasp-eval: preset=best: no such option; choose one "
                                   "of paper, recommended")
