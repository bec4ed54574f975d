"""Atomic writes leave either the old or the new file whole, and no temporary behind."""

import os

import pytest

from pushgrasp.atomic import atomic_file, atomic_path


def test_new_file_replaces_old_whole(tmp_path):
    target = tmp_path / "deep" / "out.json"
    with atomic_file(target) as f:
        f.write("old")
    with atomic_file(target) as f:
        f.write("new")
        assert target.read_text() == "old"  # not visible until the write is complete
    assert target.read_text() == "new"
    assert os.listdir(target.parent) == ["out.json"]


def test_error_keeps_old_file_and_removes_temporary(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_file(target, "wb") as f:
            f.write(b"half")
            raise RuntimeError("crash mid-write")
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["out.bin"]


def test_atomic_path_keeps_the_extension(tmp_path):
    with atomic_path(tmp_path / "plot.png") as tmp:
        assert tmp.endswith(".png") and os.path.dirname(tmp) == str(tmp_path)
        open(tmp, "wb").write(b"png")
    assert (tmp_path / "plot.png").read_bytes() == b"png"


def test_bad_mode_is_refused(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        with atomic_file(tmp_path / "x", "a"):
            pass


def test_permissions_are_those_of_a_plain_open(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    with atomic_file(tmp_path / "new.txt") as f:
        f.write("x")
    assert (tmp_path / "new.txt").stat().st_mode == plain.stat().st_mode
    os.chmod(plain, 0o640)
    with atomic_file(plain) as f:  # replacing keeps the old file's permissions
        f.write("y")
    assert plain.stat().st_mode & 0o777 == 0o640
