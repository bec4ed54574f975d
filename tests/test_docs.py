"""The documents agree with the code: the README's reproduce commands compose, its training line
is the shipped policy's provenance, and every document the code and the documents cite exists."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess

import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps.cli import reject_unknown_keys
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.learning.policy_file import shipped_policy_path, sidecar

register()
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# the real-robot procedure the README links, committed on its own: its absence is not a broken link
WRITTEN_APART = {"docs/REAL_ROBOT.md"}
HYDRA_APPS = {"pushgrasp-train": "train", "pushgrasp-eval": "eval", "pushgrasp-bench": "bench"}


def _read(rel: str) -> str:
    with open(os.path.join(ROOT, rel)) as f:
        return f.read()


def _section(text: str, title: str) -> str:
    match = re.search(rf"(?ms)^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text)
    assert match, f"no section '## {title}'"
    return match.group(1)


def reproduce_commands() -> list[str]:
    """Every command in the README's Reproduce table (a cell's backticked `pushgrasp-...`)."""
    table = [ln for ln in _section(_read("README.md"), "Reproduce").splitlines()
             if ln.startswith("|")]
    commands = [c for ln in table for c in re.findall(r"`(pushgrasp-[^`]+)`", ln)]
    assert len(commands) >= 8, commands
    return commands


def test_readme_is_at_most_200_lines_in_the_given_order():
    text = _read("README.md")
    assert len(text.splitlines()) <= 200
    titles = re.findall(r"(?m)^## (.+)$", text)
    order = ["Results at a glance", "Quick start", "Reproduce", "Configurations",
             "The real robot", "Scale-out on Ray", "Layout", "Licence and citation"]
    assert [t for t in titles if t in order] == order


@pytest.mark.parametrize("command", reproduce_commands())
def test_every_reproduce_command_resolves_its_keys(command, tmp_path):
    """Each Hydra command composes with its schema (an unknown key or bad value fails here as it
    would at start-up); ``pushgrasp-plot``'s logs exist."""
    words = shlex.split(command.replace("<VPG>", str(tmp_path)))
    app, overrides = words[0], words[1:]
    if app == "pushgrasp-plot":
        logs = [w for w in overrides if w.endswith((".jsonl", ".jsonl.gz"))]
        assert logs and all(os.path.isfile(os.path.join(ROOT, w)) for w in logs), logs
        return
    assert app in HYDRA_APPS, command
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        cfg = compose(HYDRA_APPS[app], overrides=overrides)
    reject_unknown_keys(app, cfg)


def _provenance_command() -> str:
    with open(sidecar(shipped_policy_path())) as f:
        command = json.load(f)["provenance"]["command"]
    return command.split(" (run as")[0].strip()


def test_the_readme_and_results_training_line_is_the_shipped_policys_provenance():
    provenance = _provenance_command()
    assert "agent.lr_decay_at=[1500] model.precision=fp32" in provenance
    assert provenance in reproduce_commands()
    assert f"\n{provenance}\n" in _read("docs/RESULTS.md")


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [p for p in out.stdout.splitlines() if os.path.exists(os.path.join(ROOT, p))]


def test_every_document_the_code_cites_exists():
    """A document named in the package, the tests, the configs or the scripts (``docs/...md``,
    or a document's upper-case name such as ``CONTRACTS.md``, at the top or in ``docs/``) is in
    the repository."""
    cited: dict[str, set[str]] = {}
    for path in _tracked():
        if not path.startswith(("pushgrasp/", "tests/", "docs/results/scripts/")) or \
                not path.endswith((".py", ".yaml", ".json")) or path == "tests/test_docs.py":
            continue
        text = _read(path)
        docs = re.findall(r"\b(docs/[\w./-]+\.md)\b", text)
        docs += re.findall(r"(?<![\w/.-])([A-Z][A-Z_]+\.md)\b", text)
        for doc in docs:
            cited.setdefault(doc, set()).add(path)
    assert {"docs/ARCHITECTURE.md", "docs/experiments/selection_rules.md"} <= set(cited)
    missing = {d: sorted(p) for d, p in cited.items()
               if not any(os.path.isfile(os.path.join(ROOT, where, d)) for where in ("", "docs"))}
    assert not missing, missing


def test_every_relative_link_of_the_documents_exists():
    broken = []
    for path in _tracked():
        if not path.endswith(".md"):
            continue
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", _read(path)):
            if re.match(r"[a-z]+://", target):
                continue
            found = os.path.normpath(os.path.join(os.path.dirname(path), target))
            if found in WRITTEN_APART and not os.path.exists(os.path.join(ROOT, found)):
                continue
            if not os.path.exists(os.path.join(ROOT, found)):
                broken.append(f"{path}: {target}")
    assert not broken, broken
