"""The apps' console behaviour: a mistake is one line and exit status 2, unknown keys fail whether
appended or not, --help spells the scenarios as they are chosen (and as the README does)."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps import cli
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.bench import app as bench_app

register()
ROOT = Path(__file__).resolve().parents[1]


def run_entry(monkeypatch, capsys, entry, *argv):
    """Call a console entry point in this process; (exit status, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["app", *argv])
    code = 0
    try:
        entry()
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    return tmp_path


def test_unknown_keys_are_found_appended_or_nested():
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        cfg = compose("train", overrides=["+foo=1", "+agent.bar=2", "++robot.baz=3"])
        assert sorted(cli.unknown_keys(cfg)) == ["agent.bar", "foo", "robot.baz"]
        assert cli.unknown_keys(compose("train", overrides=["model=light"])) == []


@pytest.mark.parametrize("argv, names", [
    (["foo=1"], "unknown key 'foo'"),             # Hydra's own check, reworded
    (["+foo=1"], "unknown key 'foo'"),            # Hydra would accept it silently
    (["++quick=true", "+robot.x=1"], "unknown key"),
    (["quick=abc"], "quick=abc"),                 # a value of the wrong type
    (["suite=nope"], "unknown suite='nope'"),     # the app's own check
    (["quick"], "cannot read 'quick'"),           # not key=value
])
def test_a_mistake_is_one_line_and_exit_status_2(in_tmp, monkeypatch, capsys, argv, names):
    code, out, err = run_entry(monkeypatch, capsys, bench_app.main, *argv,
                               f"hydra.run.dir={in_tmp / 'run'}")
    assert code == 2, (out, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("pushgrasp-bench: ") and names in lines[0], lines[0]
    assert "Traceback" not in err and "+foo=1" not in err  # never Hydra's "append with +" hint
    assert "HYDRA_FULL_ERROR" not in os.environ  # the entry point restores the environment


def test_verbose_or_hydra_full_error_shows_the_traceback(in_tmp, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["app", "suite=nope", "verbose=true",
                                      f"hydra.run.dir={in_tmp / 'run'}"])
    with pytest.raises(cli.UserError, match="unknown suite"):
        bench_app.main()
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    monkeypatch.setattr(sys, "argv", ["app", "+foo=1", f"hydra.run.dir={in_tmp / 'run'}"])
    with pytest.raises(cli.UnknownKeys, match="'foo'"):
        bench_app.main()
    assert os.environ["HYDRA_FULL_ERROR"] == "1"


def test_a_bug_keeps_its_traceback(in_tmp, monkeypatch, capsys):
    def broken(cfg):
        raise KeyError("a bug, not a user's mistake")

    entry = cli.hydra_app("pushgrasp-bench", "bench")(broken)
    monkeypatch.setattr(sys, "argv", ["app", f"hydra.run.dir={in_tmp / 'run'}"])
    with pytest.raises(KeyError, match="a bug"):
        entry()


def test_a_missing_option_lists_the_choices(in_tmp, monkeypatch, capsys):
    from pushgrasp.apps import calibrate

    code, _, err = run_entry(monkeypatch, capsys, calibrate.main, "robot=nope",
                             f"hydra.run.dir={in_tmp / 'run'}")
    assert code == 2
    assert err.strip() == ("pushgrasp-calibrate: robot=nope: no such option; choose one of "
                           "real, sim, twin")


def test_help_spells_scenarios_as_they_are_chosen(in_tmp, monkeypatch, capsys):
    from pushgrasp.apps import eval as eval_app

    code, out, _ = run_entry(monkeypatch, capsys, eval_app.main, "--help")
    assert code == 0
    groups = re.search(r"^  scenario: (.*)$", out, re.M)
    assert groups, out[:2000]
    names = groups.group(1).split(", ")
    assert "challenging/00" in names and "novel/02" in names and "random26" in names
    assert "scenario/challenging" not in out
    assert "\ncheckpoint: " in out and "\nscenarios:" in out  # the composed config follows


def test_readme_lists_every_group_option_with_the_same_spelling():
    readme = (ROOT / "docs" / "USAGE.md").read_text()  # the command reference the README links
    para = re.search(r"Groups \(.*?\): (.*?)\.\n\n", readme, re.S)
    assert para, "docs/USAGE.md: the 'Groups:' paragraph is missing"
    text = " ".join(para.group(1).split())
    for group in ("robot", "model", "scenario", "ablation", "primitives", "preset"):
        listed = re.search(rf"`{group}` \(([^)]*)\)", text)
        assert listed, f"README does not list the options of {group}"
        options = re.findall(r"`([^`]+)`", listed.group(1))
        assert options == cli.group_options(group), (group, options)
    assert "scenario/challenging" not in readme and "challenging/00..02" not in readme


def test_a_test_case_with_nothing_in_the_workspace_is_one_line(in_tmp, monkeypatch, capsys):
    from pushgrasp.apps import train

    case = in_tmp / "outside.txt"
    case.write_text("cube 1 0 0 0.40 0.60 0.025 0 0 0\n")
    code, _, err = run_entry(monkeypatch, capsys, train.main, "model=light", "iterations=1",
                             "scenario=file", f"scenario.testcase={case}", "progress=false",
                             f"hydra.run.dir={in_tmp / 'run'}")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("pushgrasp-train: ") and "no object inside the workspace" in err


def test_calibrate_writes_into_its_run_directory(in_tmp):
    from omegaconf import OmegaConf

    from pushgrasp.apps.calibrate import output_path

    assert output_path(OmegaConf.create({"output": "mine.json"})) == "mine.json"  # as asked
    with pytest.raises(ValueError, match="output=<path"):  # no run directory outside the app
        output_path(OmegaConf.create({"output": None}))
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        assert compose("calibrate").output is None  # the default: the run directory's file
