"""Quintic (eqs 30-32) and Ruckig trajectories: boundary conditions, limits, sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pushgrasp.hal.interfaces import JointTrajectory
from pushgrasp.kinematics.trajectory import JointLimits, plan_ruckig, quintic

vec6 = st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6).map(np.array)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(vec6, vec6, vec6, vec6, vec6, vec6, st.floats(0.05, 10.0))
def test_quintic_meets_arbitrary_boundary_conditions(q0, q1, v0, v1, a0, a1, T) -> None:
    tr = quintic(q0, q1, T, qd0=v0, qd1=v1, qdd0=a0, qdd1=a1)
    assert tr.duration == T
    p, v, a = tr.at(0.0)
    np.testing.assert_allclose(p, q0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, v0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, a0, rtol=0, atol=1e-12)
    p, v, a = tr.at(T)
    np.testing.assert_allclose(p, q1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, v1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, a1, rtol=0, atol=1e-12)


def test_quintic_coefficients_are_eq_30_and_derivatives_are_consistent() -> None:
    rng = np.random.default_rng(0)
    q0, q1, v0, v1, a0, a1 = rng.uniform(-1, 1, (6, 6))
    T = 1.7
    tr = quintic(q0, q1, T, v0, v1, a0, a1)
    c = tr.coefficients  # (6 coefficients, 6 joints)
    t = 0.63
    powers = t ** np.arange(6)
    p, v, a = tr.at(t)
    np.testing.assert_allclose(p, powers @ c, atol=1e-12)  # eq. 30
    np.testing.assert_allclose(v, (np.arange(1, 6) * powers[:5]) @ c[1:], atol=1e-12)  # eq. 31
    np.testing.assert_allclose(  # eq. 32
        a, (np.array([2, 6, 12, 20]) * powers[:4]) @ c[2:], atol=1e-12
    )
    # finite differences of the samples match the analytic derivatives
    ts, qs, qds, qdds = tr.sample(1e-4)
    np.testing.assert_allclose(np.gradient(qs, ts, axis=0)[1:-1], qds[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(qds, ts, axis=0)[1:-1], qdds[1:-1], atol=1e-5)


def test_rest_to_rest_quintic_is_the_classic_profile() -> None:
    tr = quintic(np.zeros(6), np.ones(6), 2.0)
    c = tr.coefficients[:, 0]
    np.testing.assert_allclose(c, [0, 0, 0, 10 / 8, -15 / 16, 6 / 32], atol=1e-12)
    _, qd_mid, _ = tr.at(1.0)
    np.testing.assert_allclose(qd_mid, 15 / 8 * 1 / 2.0, atol=1e-12)  # peak 15 h / (8 T)


def test_at_clamps_time_and_sample_includes_both_ends() -> None:
    tr = quintic(np.zeros(6), np.full(6, 0.5), 1.05)
    np.testing.assert_allclose(tr.at(-1.0)[0], np.zeros(6))
    np.testing.assert_allclose(tr.at(5.0)[0], np.full(6, 0.5), atol=1e-12)
    t, q, qd, qdd = tr.sample(0.1)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.05)
    assert np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 0.1 + 1e-12)
    assert q.shape == qd.shape == qdd.shape == (len(t), 6)
    np.testing.assert_allclose(q[-1], np.full(6, 0.5), atol=1e-12)
    assert isinstance(tr, JointTrajectory)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"duration": 1.0, "qd0": [1, 2]}, "qd0"),
        ({"duration": 1.0, "q1": [np.nan] * 6}, "q1"),
    ],
)
def test_quintic_rejects_bad_input(kwargs: dict, match: str) -> None:
    args = {"q0": np.zeros(6), "q1": np.ones(6)} | kwargs
    with pytest.raises(ValueError, match=match):
        quintic(**args)


LIMITS = [
    JointLimits(),
    JointLimits(max_velocity=1.0, max_acceleration=3.0, max_jerk=20.0),
    JointLimits(
        max_velocity=(3.1, 3.1, 3.1, 2.0, 2.0, 2.0),
        max_acceleration=(2.0, 2.0, 2.0, 4.0, 4.0, 4.0),
        max_jerk=50.0,
    ),
]


@pytest.mark.parametrize("limits", LIMITS)
def test_ruckig_respects_limits_and_reaches_the_target(limits: JointLimits) -> None:
    rng = np.random.default_rng(11)
    vmax, amax, jmax = limits.arrays()
    for _ in range(10):
        q0, q1 = rng.uniform(-3, 3, (2, 6))
        tr = plan_ruckig(q0, q1, limits)
        assert tr.duration > 0
        t, q, qd, qdd = tr.sample(0.002)
        np.testing.assert_allclose(q[0], q0, atol=1e-12)
        np.testing.assert_allclose(q[-1], q1, atol=1e-8)
        np.testing.assert_allclose(qd[-1], 0.0, atol=1e-8)
        np.testing.assert_allclose(qdd[-1], 0.0, atol=1e-8)
        assert np.all(np.abs(qd) <= vmax + 1e-9)
        assert np.all(np.abs(qdd) <= amax + 1e-9)
        jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]
        assert np.all(np.abs(jerk) <= jmax * (1 + 1e-6) + 1e-6)
        # time-synchronised: every moving joint is still moving until the end
        moving = np.abs(q1 - q0) > 1e-6
        late = t > 0.9 * tr.duration
        assert np.all(np.abs(qd[late][:, moving]).max(axis=0) > 0)


def test_ruckig_is_time_optimal_for_a_single_joint_bang_bang() -> None:
    """One joint, no velocity limit reached, huge jerk: the time tends to 2 sqrt(h / a)."""
    limits = JointLimits(max_velocity=100.0, max_acceleration=2.0, max_jerk=1e6)
    q1 = np.zeros(6)
    q1[0] = 0.5
    tr = plan_ruckig(np.zeros(6), q1, limits)
    assert tr.duration == pytest.approx(2 * math.sqrt(0.5 / 2.0), rel=1e-3)


def test_ruckig_with_boundary_velocities() -> None:
    q0, q1 = np.zeros(6), np.full(6, 1.0)
    qd0, qd1 = np.full(6, 0.5), np.full(6, 0.2)
    tr = plan_ruckig(q0, q1, JointLimits(), qd0=qd0, qd1=qd1)
    p, v, _ = tr.at(0.0)
    np.testing.assert_allclose(v, qd0, atol=1e-12)
    p, v, _ = tr.at(tr.duration)
    np.testing.assert_allclose(p, q1, atol=1e-8)
    np.testing.assert_allclose(v, qd1, atol=1e-8)


def test_ruckig_min_duration_stretches_short_moves() -> None:
    tr = plan_ruckig(np.zeros(6), np.full(6, 0.01), min_duration=2.0)
    assert tr.duration == pytest.approx(2.0)
    assert isinstance(tr, JointTrajectory)


def test_joint_limits_reject_non_positive_values() -> None:
    with pytest.raises(ValueError, match="max_acceleration"):
        JointLimits(max_acceleration=0.0)
    with pytest.raises(ValueError, match="max_velocity"):
        JointLimits(max_velocity=(1.0, 2.0))
    with pytest.raises(ValueError, match="q1"):
        plan_ruckig(np.zeros(6), np.zeros(3))


def test_ruckig_zero_length_move_has_zero_duration() -> None:
    q = np.full(6, 0.3)
    tr = plan_ruckig(q, q)
    assert tr.duration == 0.0
    t, qs, qds, _ = tr.sample(0.01)
    assert len(t) == 1
    np.testing.assert_allclose(qs[0], q)
    np.testing.assert_allclose(qds[0], 0.0)


def test_sample_grid_is_k_dt_then_the_end() -> None:
    """The grid is t_k = k dt for k dt < duration, then duration (what the simulator expects)."""
    tr = plan_ruckig(np.zeros(6), np.full(6, 0.1))
    dt = 0.002
    t, *_ = tr.sample(dt)
    n = math.ceil(tr.duration / dt)
    assert len(t) == n + 1
    np.testing.assert_allclose(t[:-1], np.arange(n) * dt, atol=1e-15)
    assert t[-1] == tr.duration
