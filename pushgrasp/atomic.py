"""Atomic file writes: a file is either its old whole self or its new whole self, never half.

Every writer of the project (checkpoints, logs, reports, pose files, test cases, benchmark JSON)
goes through here: the data goes to a temporary file in the same folder, is flushed to disk,
and is then moved over the target with ``os.replace``; on any error the temporary is removed
and the old file is left untouched. The new file gets the old one's permissions, or those a
plain ``open()`` would give (0666 less the umask), not the owner-only mode of a temporary file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_DEFAULT_MODE = _default_mode()  # read once: os.umask can only be read by setting it


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path beside ``path`` (same extension, so writers that infer the format
    from the name still work); on clean exit it replaces ``path``."""
    path = os.path.abspath(os.fspath(path))
    directory, name = os.path.split(path)
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp" +
                               os.path.splitext(name)[1])
    os.close(fd)
    try:
        yield tmp
        try:
            mode = os.stat(path).st_mode & 0o7777
        except FileNotFoundError:
            mode = _DEFAULT_MODE
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@contextmanager
def atomic_file(path: str | os.PathLike, mode: str = "w", encoding: str | None = None,
                newline: str | None = None) -> Iterator[IO]:
    """Open ``path`` for writing atomically (``mode`` "w" or "wb"; ``encoding`` and ``newline``
    as for ``open``); flushed and fsync'ed before it replaces the old file."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file mode must be 'w' or 'wb', got {mode!r}")
    text = "b" not in mode
    with atomic_path(path) as tmp:
        with open(tmp, mode, encoding=(encoding or "utf-8") if text else None,
                  newline=newline if text else None) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
