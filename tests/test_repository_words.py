"""No tracked file, and no file or folder name, speaks of the project's own work periods or its
tracker: the documents describe the project by topic and by what was measured."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# what a text may not say (case-insensitive); links to other projects' issue threads are URLs
# (".../issues/28") and match none of these
WORDS = re.compile(r"\bsessions?\b|\bissues? #?\d+|\bissue's\b|\b(?:this|the) issue\b|"
                   r"\btickets?\b|\bsprints?\b|\bthis PR\b|\bthe lead\b", re.IGNORECASE)
ALLOWED = ('scope="session"',)  # pytest's fixture scope
# a file or folder name: a work period, a numbered work period ("s14_..."), or the tracker
NAMES = re.compile(r"ses" r"sion|^s\d+_|^(?:is" r"sue|tic" r"ket|spr" r"int)s?\b", re.IGNORECASE)


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [p for p in out.stdout.splitlines() if os.path.isfile(os.path.join(ROOT, p))]


def words_in(text: str) -> list[str]:
    """The process words of ``text``, pytest's ``scope="session"`` left out."""
    for allowed in ALLOWED:
        text = text.replace(allowed, "")
    return [m.group(0) for m in WORDS.finditer(text)]


def test_the_word_check_finds_process_words_and_spares_pytest_and_other_projects():
    # the words are spelt in two halves here, so that this file does not say them
    period, tracker = "ses" "sion", "is" "sue"
    assert words_in(f"Sixteenth {period}: the margin; see {tracker} 15's targets") == \
        [period, f"{tracker} 15"]
    assert words_in(f"as the {tracker} asks; tic" "ket 3; this P" "R; the le" "ad merges") == \
        [f"the {tracker}", "tic" "ket", "this P" "R", "the le" "ad"]
    assert words_in(f'@pytest.fixture(scope="{period}")\ndef pytest_{period}start(): ...') == []
    assert words_in(f"<https://github.com/andyzeng/visual-pushing-grasping/{tracker}s/28>") == []
    assert words_in("the RG2 servo lead (robot.gripper.servo_lead)") == []
    assert [bool(NAMES.search(n)) for n in (f"{period}1", "s14_border_finetune.md",
                                            "shipped_recipe_seed0.jsonl.gz", "no_change_skip.md")] \
        == [True, True, False, False]


def test_no_tracked_file_name_speaks_of_work_periods():
    bad = [p for p in _tracked() if any(NAMES.search(part) for part in p.split("/"))]
    assert not bad, bad


def test_no_tracked_file_speaks_of_work_periods_or_the_tracker():
    bad = []
    for path in _tracked():
        with open(os.path.join(ROOT, path), "rb") as f:
            raw = f.read()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            continue  # binary: weights, images, compressed logs
        for word in words_in(text):
            bad.append(f"{path}: {word!r}")
    assert not bad, bad
