"""Geometric inverse kinematics (eqs 5-24): fk round trips, singular and unreachable poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pushgrasp.kinematics import dh, ik

TWO_PI = 2 * math.pi


def _angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.remainder(np.asarray(a) - np.asarray(b) + math.pi, TWO_PI) - math.pi)


def _contains(solutions: np.ndarray, q: np.ndarray, tol: float) -> bool:
    return bool(np.any(_angle_diff(solutions, q).max(axis=1) < tol))


def test_1000_random_poses_every_solution_reproduces_the_pose() -> None:
    rng = np.random.default_rng(42)
    lo, hi = dh.JOINT_LIMITS[:, 0], dh.JOINT_LIMITS[:, 1]
    worst_fk = worst_recovery = 0.0
    counts = []
    for q in rng.uniform(lo, hi, size=(1200, 6)):
        T = dh.fk(q)
        sols = ik.ik(T, q6_ref=q[5])
        counts.append(len(sols))
        assert 1 <= len(sols) <= 8
        assert np.all(sols > -math.pi) and np.all(sols <= math.pi)
        for s in sols:
            worst_fk = max(worst_fk, float(np.abs(dh.fk(s) - T).max()))
        worst_recovery = max(worst_recovery, float(_angle_diff(sols, q).max(axis=1).min()))
    assert worst_fk < 1e-9
    assert worst_recovery < 1e-7  # the generating configuration is among the solutions
    assert max(counts) == 8 and sum(c == 8 for c in counts) > 600


def test_solutions_are_distinct_branches() -> None:
    rng = np.random.default_rng(1)
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    sols = ik.ik(dh.fk(q))
    assert len(sols) == 8
    for i in range(8):
        for j in range(i + 1, 8):
            assert _angle_diff(sols[i], sols[j]).max() > 1e-3
    # shoulder branch pairs share theta1, the elbow flips the sign of theta3
    assert np.allclose(sols[:4, 0], sols[0, 0]) and np.allclose(sols[4:, 0], sols[4, 0])
    np.testing.assert_allclose(sols[0::2, 2], -sols[1::2, 2], atol=1e-12)
    del rng


def test_ik_batch_agrees_with_ik() -> None:
    rng = np.random.default_rng(7)
    Q = rng.uniform(-math.pi, math.pi, size=(1000, 6))
    Ts = dh.fk_batch(Q)
    sols, valid = ik.ik_batch(Ts, q6_ref=Q[:, 5])
    assert sols.shape == (1000, 8, 6) and valid.shape == (1000, 8)
    assert np.all(np.isnan(sols[~valid]))
    good = sols[valid]
    owner = np.nonzero(valid)[0]
    np.testing.assert_allclose(dh.fk_batch(good), Ts[owner], atol=1e-9)
    for n in range(0, 1000, 25):
        scalar = ik.ik(Ts[n], q6_ref=Q[n, 5])
        assert valid[n].sum() == len(scalar)
        for s in scalar:
            assert _contains(sols[n][valid[n]], s, 1e-9)
        assert _contains(sols[n][valid[n]], Q[n], 1e-7)


def test_ik_batch_marks_unreachable_poses_invalid() -> None:
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.3]
    on_axis = np.eye(4)
    on_axis[:3, 3] = [0.0, 0.0, 0.5]
    reachable = dh.fk(np.array([0.1, -1.0, 1.0, -1.5, -1.5, 0.0]))
    sols, valid = ik.ik_batch(np.stack([far, on_axis, reachable]))
    assert not valid[0].any() and not valid[1].any()
    assert valid[2].sum() == len(ik.ik(reachable)) >= 1


def _recovery_tol(q: np.ndarray) -> float:
    """How well q can be recovered from its pose: at the elbow singularity acos loses half the
    digits; near the wrist singularity theta6 (and theta4) are known to ~eps / |s5|; the two
    compound. Capped at 0.1 rad (beyond that only the fk round trip is meaningful)."""
    s3, s5 = abs(math.sin(q[2])), abs(math.sin(q[4]))
    k5 = s5 if s5 >= ik.WRIST_SINGULAR_TOL else 1.0
    return min(0.1, 1e-7 + 1e-13 / (max(s3, 1e-8) * k5))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.lists(
        st.floats(-TWO_PI, TWO_PI, allow_nan=False, allow_infinity=False), min_size=6, max_size=6
    )
)
def test_ik_nearest_returns_the_reference_configuration(q: list[float]) -> None:
    """With q_ref = q, the nearest solution is q itself, including its +-2 pi turns.

    q keeps twice its recovery tolerance from the limits (else the noise may cross a limit)."""
    lo, hi = dh.JOINT_LIMITS[:, 0], dh.JOINT_LIMITS[:, 1]
    q_arr = np.clip(np.array(q), lo + 1e-6, hi - 1e-6)
    margin = 2 * _recovery_tol(q_arr) + 1e-6
    q_arr = np.clip(np.array(q), lo + margin, hi - margin)
    T = dh.fk(q_arr)
    got = ik.ik_nearest(T, q_arr)
    np.testing.assert_allclose(dh.fk(got), T, atol=1e-9)
    np.testing.assert_allclose(got, q_arr, atol=_recovery_tol(q_arr))
    assert np.all(got >= lo) and np.all(got <= hi)


def _brute_force_nearest(T: np.ndarray, q_ref: np.ndarray, limits: np.ndarray) -> float:
    """Smallest squared distance to q_ref over all solutions and all their 2 pi turns in limits."""
    best = math.inf
    for s in ik.ik(T, q6_ref=q_ref[5]):
        cost = 0.0
        for j in range(6):
            cands = [s[j] + k * TWO_PI for k in range(-3, 4)]
            cands = [c for c in cands if limits[j, 0] - 1e-12 <= c <= limits[j, 1] + 1e-12]
            if not cands:
                cost = math.inf
                break
            cost += min((c - q_ref[j]) ** 2 for c in cands)
        best = min(best, cost)
    return best


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.lists(st.floats(-math.pi, math.pi), min_size=6, max_size=6),
    st.lists(st.floats(-TWO_PI, TWO_PI), min_size=6, max_size=6),
    st.floats(0.5, math.pi),
)
def test_ik_nearest_is_the_brute_force_nearest(
    q: list[float], q_ref: list[float], half_range: float
) -> None:
    limits = dh.JOINT_LIMITS.copy()
    limits[0] = [-half_range, half_range]  # a tighter shoulder-pan range than the UR5's
    T = dh.fk(np.array(q))
    ref = np.array(q_ref)
    expected = _brute_force_nearest(T, ref, limits)
    if math.isinf(expected):
        with pytest.raises(ik.UnreachableError):
            ik.ik_nearest(T, ref, limits)
        return
    got = ik.ik_nearest(T, ref, limits)
    assert np.all(got >= limits[:, 0]) and np.all(got <= limits[:, 1])
    np.testing.assert_allclose(dh.fk(got), T, atol=1e-9)
    assert float(np.sum((got - ref) ** 2)) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_ik_nearest_uses_2pi_equivalents_inside_limits() -> None:
    q = np.array([-0.5, -1.0, 1.2, -1.5, -1.6, -0.4])
    T = dh.fk(q)
    turns = np.array([TWO_PI, 0, 0, TWO_PI, 0, TWO_PI])
    ref = q + turns + 0.01
    got = ik.ik_nearest(T, ref)
    np.testing.assert_allclose(got, q + turns, atol=1e-9)
    # with the turned joint 6 forbidden, the nearest is the unturned joint 6
    limits = dh.JOINT_LIMITS.copy()
    limits[5] = [-math.pi, math.pi]
    got = ik.ik_nearest(T, ref, limits)
    np.testing.assert_allclose(got, q + np.array([TWO_PI, 0, 0, TWO_PI, 0, 0]), atol=1e-9)


def test_ik_nearest_raises_when_no_solution_is_inside_the_limits() -> None:
    q = np.array([0.5, -1.0, 1.2, -1.5, -1.6, 0.4])
    limits = dh.JOINT_LIMITS.copy()
    limits[4] = [0.0, 0.5]  # every solution has theta5 = +-1.6 (mod 2 pi)
    with pytest.raises(ik.UnreachableError, match="joint limits") as info:
        ik.ik_nearest(dh.fk(q), q, limits)
    assert info.value.reason == "joint_limits"


@pytest.mark.parametrize("q5", [0.0, math.pi, -math.pi])
def test_wrist_singularity_takes_theta6_from_the_reference(q5: float) -> None:
    q = np.array([0.4, -1.1, 1.3, -0.6, q5, 0.9])
    T = dh.fk(q)
    for q6_ref in (-2.0, 0.0, 1.0):
        sols = ik.ik(T, q6_ref=q6_ref)
        singular = sols[np.abs(np.sin(sols[:, 4])) < 1e-9]
        assert len(singular) >= 1
        np.testing.assert_allclose(singular[:, 5], q6_ref, atol=1e-12)
        for s in sols:
            np.testing.assert_allclose(dh.fk(s), T, atol=1e-9)
    ref = np.array([0.4, -1.1, 1.3, -0.6, q5, 2.5])
    got = ik.ik_nearest(T, ref)
    assert got[5] == pytest.approx(2.5, abs=1e-12)
    np.testing.assert_allclose(dh.fk(got), T, atol=1e-9)


@pytest.mark.parametrize("q5", [1e-12, 1e-9, 1e-7, 1e-5, math.pi - 1e-8])
def test_near_wrist_singularity_solutions_still_reproduce_the_pose(q5: float) -> None:
    q = np.array([-0.7, -1.4, 1.0, -1.2, q5, -0.3])
    T = dh.fk(q)
    sols = ik.ik(T, q6_ref=q[5])
    for s in sols:
        np.testing.assert_allclose(dh.fk(s), T, atol=1e-9)
    # at or next to the singularity theta4 + theta6 is what matters; the pose is matched
    assert len(sols) >= 2


def test_singular_wrist_on_a_stretched_arm_picks_a_theta6_that_reaches() -> None:
    """At s5 = 0 with the elbow straight, theta6 = q6_ref would put the wrist out of reach: the
    nearest reaching theta6 is used instead (the pose is reachable)."""
    q = np.array([0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    T = dh.fk(q)
    sols = ik.ik(T, q6_ref=3.0)
    assert len(sols) >= 1
    for s in sols:
        np.testing.assert_allclose(dh.fk(s), T, atol=1e-9)
    # the reaching theta6 nearest to 3.0 lies on the boundary of the reachable arc
    assert 0.0 < abs(math.remainder(sols[0, 5] - 3.0, TWO_PI)) < math.pi
    assert _contains(ik.ik(T, q6_ref=0.0), q, 1e-6)
    got = ik.ik_nearest(T, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 3.0]))
    np.testing.assert_allclose(dh.fk(got), T, atol=1e-9)


def test_stretched_elbow_and_shoulder_boundary_return_one_copy_per_branch() -> None:
    stretched = np.array([0.2, -0.8, 0.0, -1.0, 1.2, 0.3])  # elbow straight: theta3 = 0
    T = dh.fk(stretched)
    sols = ik.ik(T)
    assert _contains(sols, stretched, 1e-6)
    for s in sols:
        np.testing.assert_allclose(dh.fk(s), T, atol=1e-9)
    for i in range(len(sols)):
        for j in range(i + 1, len(sols)):
            assert _angle_diff(sols[i], sols[j]).max() > 1e-9
    # wrist centre exactly d4 from the base axis: the two shoulder branches coincide
    T2 = np.eye(4)
    T2[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    T2[:3, 3] = [0.0, -dh.D4, 0.2]  # wrist centre p + d6 e_z
    sols2 = ik.ik(T2)
    assert np.allclose(sols2[:, 0], sols2[0, 0])
    for s in sols2:
        np.testing.assert_allclose(dh.fk(s), T2, atol=1e-9)


def test_unreachable_too_far() -> None:
    T = np.eye(4)
    T[:3, 3] = [1.2, 0.3, 0.2]
    with pytest.raises(ik.UnreachableError, match="beyond the arm's reach") as info:
        ik.ik(T)
    assert info.value.reason == "too_far"
    with pytest.raises(ik.UnreachableError):
        ik.ik_nearest(T, np.zeros(6))


def test_unreachable_near_base_axis() -> None:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.05, 0.02, 0.4]  # wrist centre 5.4 cm from the base axis < d4
    with pytest.raises(ik.UnreachableError, match="base axis") as info:
        ik.ik(T)
    assert info.value.reason == "near_base_axis"
    assert isinstance(info.value, ValueError)


def test_workspace_poses_are_reachable_with_the_gripper_down() -> None:
    """The tabletop workspace of the project (x in [-0.724, -0.276], |y| <= 0.224)."""
    home = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    for x in np.linspace(-0.724, -0.276, 5):
        for y in np.linspace(-0.224, 0.224, 5):
            T = np.eye(4)
            T[:3, :3] = np.diag([1.0, -1.0, -1.0])
            T[:3, 3] = [x, y, 0.25]
            q = ik.ik_nearest(T, home)
            np.testing.assert_allclose(dh.fk(q), T, atol=1e-9)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(3), "shape|4, 4"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "proper rotation"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "proper rotation"),
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1.0]]), "bottom row"),
    ],
)
def test_bad_poses_are_rejected_clearly(bad: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ik.ik(bad)


def test_ik_nearest_rejects_bad_reference_and_limits() -> None:
    T = dh.fk(np.array([0.1, -1.0, 1.0, -1.5, -1.5, 0.0]))
    with pytest.raises(ValueError, match="q_ref"):
        ik.ik_nearest(T, np.zeros(5))
    with pytest.raises(ValueError, match="limits"):
        ik.ik_nearest(T, np.zeros(6), np.zeros((5, 2)))
