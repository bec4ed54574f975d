"""Real-time scheduling of the latency-bound threads (``hal.real.realtime``): the fake
controller's loop and the RTDE receiver run under SCHED_FIFO exactly when the OS grants it, and
the twin holds Python's switch interval down while it is open."""

from __future__ import annotations

import os
import sys
import threading
import time

import pytest

from pushgrasp.hal.fake.controller import FakeURController
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.realtime import make_realtime


def _policy_of(thread_name: str) -> int:
    th = next(t for t in threading.enumerate() if t.name == thread_name)
    assert th.native_id is not None
    return os.sched_getscheduler(th.native_id)


def _os_grants_fifo() -> bool:
    granted: list[bool] = []

    def probe() -> None:  # in a thread of its own: the test's thread keeps its scheduling
        granted.append(make_realtime(1))

    th = threading.Thread(target=probe)
    th.start()
    th.join()
    return granted[0]


def test_priority_zero_changes_nothing_and_bad_priorities_are_named():
    before = os.sched_getscheduler(0)
    assert make_realtime(0) is False and os.sched_getscheduler(0) == before
    with pytest.raises(ValueError, match="1..99"):
        make_realtime(100)
    with pytest.raises(ValueError, match="rt_priority=-1"):
        rtde.RTDEClient("127.0.0.1", rt_priority=-1)
    with pytest.raises(ValueError, match="realtime_priority=120"):
        FakeURController(realtime_priority=120)


def test_controller_loop_and_receiver_run_under_fifo_exactly_when_granted():
    fifo = _os_grants_fifo()
    with FakeURController(realtime_priority=3) as fake, \
            rtde.RTDEClient("127.0.0.1", fake.rtde_port, rt_priority=2) as client:
        client.setup_outputs(["timestamp"], 500.0)
        client.start()
        client.wait_for_state(0, timeout=2.0)
        assert fake.realtime is fifo and client.realtime is fifo
        want = os.SCHED_FIFO if fifo else os.SCHED_OTHER
        assert _policy_of("fake-ur-physics") == want
        assert _policy_of("rtde-receiver") == want
        if fifo:
            th = next(t for t in threading.enumerate() if t.name == "fake-ur-physics")
            assert os.sched_getparam(th.native_id or 0).sched_priority == 3
    with FakeURController() as plain:  # priority 0: the loop keeps ordinary scheduling
        time.sleep(0.05)
        assert plain.realtime is False and _policy_of("fake-ur-physics") == os.SCHED_OTHER


def test_the_twin_holds_the_switch_interval_down_while_open():
    pytest.importorskip("mujoco")
    pytest.importorskip("pyrealsense2")
    os.environ.setdefault("MUJOCO_GL", "egl")
    from pushgrasp.hal.twin.cell import TwinCell
    from pushgrasp.hal.twin.config import TwinConfig

    before = sys.getswitchinterval()
    assert before > 0.0005
    a = TwinCell(TwinConfig(time_scale=4.0, switch_interval=0.0005), seed=0)
    try:
        assert sys.getswitchinterval() == pytest.approx(0.0005)
        b = TwinCell(TwinConfig(time_scale=4.0, switch_interval=0.001), seed=0)
        b.close()
        assert sys.getswitchinterval() == pytest.approx(0.0005)  # a is still open
    finally:
        a.close()
    assert sys.getswitchinterval() == pytest.approx(before)
    # closed in the order opened, each close gives back its own hold: b's 1 ms stays
    a = TwinCell(TwinConfig(time_scale=4.0, switch_interval=0.0005), seed=0)
    b = TwinCell(TwinConfig(time_scale=4.0, switch_interval=0.001), seed=0)
    try:
        a.close()
        assert sys.getswitchinterval() == pytest.approx(0.001)
    finally:
        a.close()
        b.close()
    assert sys.getswitchinterval() == pytest.approx(before)
