"""Real-time scheduling of one latency-bound thread (an RTDE receiver, a controller's loop).

``make_realtime(priority)`` puts the calling thread under Linux's ``SCHED_FIFO`` at ``priority``
(1-99), as UR's controller runs its own loop and as SDU Robotics' ``ur_rtde`` offers for its
receive thread (``rt_priority``): the thread then runs as soon as it wakes, ahead of every
ordinary thread on the machine. Best effort: where the process may not (no ``CAP_SYS_NICE`` and
``ulimit -r`` below ``priority``, or no ``SCHED_FIFO`` on this OS) the thread keeps its ordinary
scheduling, and the first refusal is logged once with how to allow it.
"""

from __future__ import annotations

import logging
import os
import threading

log = logging.getLogger(__name__)

_warned = threading.Event()


def check_priority(priority: int, key: str) -> int:
    """``priority`` as an int, or ``ValueError`` naming ``key`` unless it is a ``SCHED_FIFO``
    priority (1..99) or 0 (ordinary scheduling)."""
    if not 0 <= int(priority) <= 99:
        raise ValueError(f"{key}={priority} must be a SCHED_FIFO priority 1..99 "
                         "(0: ordinary scheduling)")
    return int(priority)


def make_realtime(priority: int) -> bool:
    """``SCHED_FIFO`` at ``priority`` for the calling thread; True if granted, False where the
    OS refuses (see module docstring). ``priority`` 0 changes nothing and returns False."""
    priority = check_priority(priority, "real-time priority")
    if priority == 0:
        return False
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        _refused(priority, "this OS has no SCHED_FIFO")
        return False
    try:
        setter(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: the calling thread
    except (PermissionError, OSError) as exc:
        _refused(priority, f"{exc.strerror or exc}; allow it with `ulimit -r {priority}` "
                           "(limits.conf rtprio) or CAP_SYS_NICE")
        return False
    return True


def _refused(priority: int, why: str) -> None:
    if not _warned.is_set():
        _warned.set()
        log.info("real-time priority %d refused for thread %s (%s): it runs with ordinary "
                 "scheduling", priority, threading.current_thread().name, why)
