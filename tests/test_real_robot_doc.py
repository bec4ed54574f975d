"""docs/REAL_ROBOT.md: every command in it composes (its Hydra keys exist and its values pass
the robot configs' checks), and its safety checklist names what a first run needs."""

from __future__ import annotations

import importlib
import pathlib
import re

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from pushgrasp.apps.config import to_objects

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "REAL_ROBOT.md"
APPS = {"pushgrasp-eval": "eval", "pushgrasp-calibrate": "calibrate"}


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", DOC.read_text(), flags=re.S)
    return [line.strip() for b in blocks for line in b.splitlines()
            if line.strip().startswith("pushgrasp-")]


def test_the_guide_has_the_twin_and_the_real_commands():
    apps = [(c.split()[0], "robot=twin" in c, "robot=real" in c) for c in _commands()]
    assert {a for a, *_ in apps} == set(APPS)
    for app in APPS:
        assert any(a == app and twin for a, twin, _ in apps), f"{app} on the twin"
        assert any(a == app and real for a, _, real in apps), f"{app} on the real robot"


@pytest.mark.parametrize("command", _commands())
def test_every_command_composes_and_its_robot_config_is_valid(command):
    app, *overrides = command.replace("<ur5-ip>", "192.168.1.100").split()
    importlib.import_module(f"pushgrasp.apps.{APPS[app]}")  # registers the app's schema
    with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
        cfg = compose(APPS[app], overrides=overrides)
    OmegaConf.to_container(cfg, resolve=True)
    robot = to_objects(cfg, "robot")["robot"]  # the typed config, with its value checks
    assert robot.backend in ("twin", "real")


def test_the_safety_checklist_names_what_a_first_run_needs():
    text = DOC.read_text()
    checklist = text[text.index("## 2. Safety checklist"):text.index("## 3.")]
    for item in ("e-stop", "robot.dry_run=true", "primitives=real", "robot.safety.safe_box",
                 "robot.speed_fraction", "speed slider"):
        assert item in checklist, item
