"""``pushgrasp-bench suite=twin``: the late-package count against streams whose lateness is
known, and one short measurement on the running twin (figures are the benchmark's, not tested)."""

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
    ts, rx = _stream(2000, jitter=0.9 * P)
    assert not bench.late_packages(ts, rx, P).any()


def test_a_stall_makes_every_package_it_delays_late():
    ts, rx = _stream(2000)
    rx[1000:] += 0.020  # the loop stalls 20 ms, then sends on time again...
    rx[1000:1010] = rx[1010]  # ...after a burst of the 10 packages it held back
    late = bench.late_packages(ts, rx, P)
    # delayed beyond one period: packages 1000..1009 of the burst plus the shifted stream,
    # until the 1 s window has forgotten the earlier, better schedule
    assert late[:1000].sum() == 0
    assert late[1000:1010].all()
    window_end = np.searchsorted(rx, rx[999] + bench.WINDOW, side="right")
    assert late[1010:window_end].all() and not late[window_end:].any()


def test_a_controller_that_cannot_keep_its_rate_sends_late_packages():
    ts, rx = _stream(3000)
    rx[1500:] = rx[1500:] + np.arange(1500) * 0.2 * P  # 20 % slower from package 1500 on
    late = bench.late_packages(ts, rx, P)
    assert late[:1506].sum() == 0  # 0.4 ms behind per package: a period behind after 5
    assert late[1506:].all()


def test_time_scale_divides_periods_and_timestamps():
    ts, rx = _stream(1000, time_scale=4.0, jitter=0.2 * P)
    assert not bench.late_packages(ts, rx, P, time_scale=4.0).any()
    rx[500] += 0.6 * P  # late by more than a period of wall time at 4x (0.5 ms)
    assert bench.late_packages(ts, rx, P, time_scale=4.0)[500]


def test_the_suite_is_registered_and_measures_the_running_twin():
    pytest.importorskip("mujoco")
    pytest.importorskip("pyrealsense2")
    assert SUITES["twin"] == "pushgrasp.bench.twin"
    s = bench.stream_while_rendering(500.0, 0.5, render=True)
    assert s["packages"] > 20 and s["renders_per_s"] > 0
    assert 0.0 <= s["late_pct"] <= 100.0 and s["late"] <= s["packages"]
