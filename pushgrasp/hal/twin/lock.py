"""The twin's world lock, checked: every read or change of its MuJoCo state holds it.

The controller's thread steps the twin's ``SimWorld`` under the controller's lock
(``TwinCell.lock``); everything else that touches that world (the table's side channel, the
camera's state copy, the calibration's true pose, a test reading ``qpos``) must hold the same
lock, or an unlocked ``mj_forward`` beside ``mj_step`` corrupts MuJoCo's stack.
:func:`check_world_lock` makes that rule fail loudly instead of racing: from then on, reaching
the world's ``data`` or ``model`` from a thread that does not hold the lock raises
:class:`WorldLockError` naming the fix. The plain simulation (``robot=sim``) never calls it.
"""

from __future__ import annotations

import threading
from typing import Any

__all__ = ["WorldLockError", "check_world_lock"]

_GUARDED = ("data", "model")
_classes: dict[type, type] = {}
_classes_lock = threading.Lock()


class WorldLockError(RuntimeError):
    """The twin's MuJoCo world was reached without holding its lock."""


def _owned(lock: Any) -> bool:
    return bool(lock._is_owned())  # threading.RLock's own ownership check (as Condition uses)


def _guarded_attribute(name: str) -> property:
    def get(self):
        lock = self.__dict__.get("_world_lock")
        if lock is not None and not _owned(lock):
            raise WorldLockError(
                f"the twin's MuJoCo world ({name}) was reached from thread "
                f"{threading.current_thread().name!r} without its lock, while the "
                "controller's thread steps it: hold TwinCell.lock (the controller's lock) "
                "around the read")
        return self.__dict__[name]

    def set_(self, value) -> None:
        self.__dict__[name] = value

    return property(get, set_)


def _guarded_class(cls: type) -> type:
    with _classes_lock:
        if cls not in _classes:
            attrs = {n: _guarded_attribute(n) for n in _GUARDED}
            _classes[cls] = type(f"Locked{cls.__name__}", (cls,), attrs)
        return _classes[cls]


def check_world_lock(world: Any, lock: Any) -> None:
    """From now on, ``world.data`` and ``world.model`` raise :class:`WorldLockError` in a thread
    that does not hold ``lock`` (a ``threading.RLock``)."""
    if not hasattr(lock, "_is_owned"):
        raise TypeError(f"check_world_lock needs a threading.RLock, got {type(lock).__name__}")
    if type(world) not in _classes.values():
        world.__class__ = _guarded_class(type(world))
    world.__dict__["_world_lock"] = lock
