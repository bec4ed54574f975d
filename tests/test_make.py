"""``make test`` on a fresh machine: the Makefile finds the system libraries the extras load and
installs them (root with apt) or prints the one command that does."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _make_system_libs(tmp_path, listed: str, uid: str) -> subprocess.CompletedProcess:
    """``make system-libs`` with an ``ldconfig -p`` that lists ``listed`` and an ``id -u`` of
    ``uid`` (no apt-get on the PATH, so nothing is installed)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "ldconfig").write_text(f"#!/bin/sh\nprintf '%s\\n' '{listed}'\n")
    (bin_dir / "id").write_text(f"#!/bin/sh\necho {uid}\n")
    for tool in ("sh", "grep", "make", "printf", "echo"):
        found = shutil.which(tool)
        if found and not (bin_dir / tool).exists():
            os.symlink(found, bin_dir / tool)
    for f in bin_dir.iterdir():
        f.chmod(0o755)
    env = {"PATH": str(bin_dir), "HOME": str(tmp_path)}
    return subprocess.run([shutil.which("make"), "-s", "-C", ROOT, "system-libs",
                           f"LDCONFIG={bin_dir / 'ldconfig'}"], env=env, capture_output=True,
                          text=True, timeout=60)


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_prints_the_one_apt_command_for_the_missing_system_libraries(tmp_path):
    proc = _make_system_libs(tmp_path, "libGL.so.1 (libc6,x86-64) => /usr/lib/libGL.so.1",
                             uid="1000")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ("missing system libraries; install them with: "
                                   "sudo apt-get install -y libusb-1.0-0 libegl1")


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_says_nothing_where_every_system_library_is_there(tmp_path):
    listed = "libusb-1.0.so.0 => /x\\nlibEGL.so.1 => /y\\nlibGL.so.1 => /z"
    proc = _make_system_libs(tmp_path, listed, uid="0")
    assert proc.returncode == 0 and proc.stdout == "", proc.stdout + proc.stderr
