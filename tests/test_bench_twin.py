"""``pushgrasp-bench suite=twin``: the late-package count against streams whose lateness is
known, and one short measurement on the running twin (its figures are the benchmark's, never a
test's)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pushgrasp.bench import twin as bench  # noqa: E402
from pushgrasp.bench.app import SUITES  # noqa: E402

P = 0.002  # s, 500 Hz


def _stream(n: int, time_scale: float = 1.0, jitter: float = 0.0, seed: int = 0):
    ts = np.arange(n) * P
    rx = 100.0 + ts / time_scale + np.random.default_rng(seed).uniform(0, jitter, n)
    return ts, rx


def test_an_even_stream_has_no_late_package_even_with_sub_period_jitter():
    ts, rx = _stream(2000, jitter=0.99 * P)
    assert not bench.late_packages(ts, rx, P).any()


def test_a_stall_is_one_late_package_and_its_burst_is_not_late():
    ts, rx = _stream(2000)
    rx[1000] += 0.0291  # the loop stalls 29.1 ms...
    rx[1001:1015] = rx[1000] + np.arange(1, 15) * 1e-6  # ...sends the 14 it held back at once
    assert np.all(np.diff(rx) > 0)  # and is on schedule again from package 1015 on
    late = bench.late_packages(ts, rx, P)
    assert np.flatnonzero(late).tolist() == [1000]
    assert bench.longest_gap(rx) == pytest.approx(P + 0.0291)


def test_a_controller_that_cannot_keep_its_rate_sends_late_packages():
    ts, rx = _stream(3000)
    rx[1500:] = rx[1500] + np.arange(1500) * 2.1 * P  # from package 1500 on, at under half rate
    late = bench.late_packages(ts, rx, P)
    assert late[:1500].sum() == 0 and late[1501:].all()


def test_time_scale_divides_periods_and_timestamps():
    ts, rx = _stream(1000, time_scale=4.0, jitter=0.2 * P)
    assert not bench.late_packages(ts, rx, P, time_scale=4.0).any()
    rx[500:] += 0.6 * P  # one package more than a period of wall time at 4x (0.5 ms) late
    assert np.flatnonzero(bench.late_packages(ts, rx, P, time_scale=4.0)).tolist() == [500]
    assert not bench.late_packages(ts, rx, P, time_scale=1.0).any()  # at 1x: within 2 ms


def test_late_packages_are_told_apart_by_where_they_became_late():
    ts, rx = _stream(1000)
    sent = np.c_[ts, rx - 50e-6]  # each package leaves the controller 50 us before it arrives
    sent[300:, 1] += 0.005  # the controller's loop stalls 5 ms before package 300...
    rx[300:] += 0.005
    rx[700:] += 0.005  # ...and the receiver alone stalls 5 ms before package 700
    late = bench.late_packages(ts, rx, P)
    assert np.flatnonzero(late).tolist() == [300, 700]
    when_sent = bench.late_when_sent(ts, late, sent, P)
    assert np.flatnonzero(when_sent).tolist() == [300]


def test_the_suite_is_registered_and_measures_the_running_twin():
    pytest.importorskip("mujoco")
    pytest.importorskip("pyrealsense2")
    assert SUITES["twin"] == "pushgrasp.bench.twin"
    s = bench.stream_while_rendering(500.0, 0.5, render=True)
    assert s["packages"] > 20 and s["renders_per_s"] > 0
    assert 0.0 <= s["late_pct"] <= 100.0 and s["late"] <= s["packages"]
    assert 0.0 <= s["late_when_sent"] <= s["late"]


def test_an_evaluation_run_on_the_twin_is_timed_and_stops_the_controller_it_built():
    pytest.importorskip("mujoco")
    pytest.importorskip("pyrealsense2")
    import threading

    before = {t.ident for t in threading.enumerate() if t.name == "fake-ur-physics"}
    seconds, actions, faults = bench.eval_run_seconds(["robot=twin", "robot.time_scale=4",
                                                       "robot.real.camera.warmup_frames=1"], 1)
    assert seconds > 0 and actions == 1 and faults in (0, 1)
    left = {t.ident for t in threading.enumerate() if t.name == "fake-ur-physics"} - before
    assert not left, "the twin's 500 Hz loop must not outlive the evaluation"
