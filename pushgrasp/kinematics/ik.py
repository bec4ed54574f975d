"""Analytic inverse kinematics of the UR5 (paper section 3.2.3, eqs 5-24, the geometric method).

For a pose ``T`` of ``tool0`` in ``base`` (the D-H chain of :mod:`pushgrasp.kinematics.dh`):

1. theta1 (eqs 5-7): the wrist centre ``P05 = p - d6 z`` must lie on a tangent of the circle of
   radius ``d4`` around the base axis: ``theta1 = atan2(P05y, P05x) +- acos(d4 / |P05xy|) + pi/2``
   (shoulder left / right).
2. theta5 (eqs 8-11): ``cos theta5 = (s1 p_x - c1 p_y - d4) / d6`` (wrist up / down, +-); the
   sign-free ``|sin theta5|`` comes from eqs 14-16, and ``theta5 = +-atan2(|s5|, c5)`` keeps full
   precision near the singularity where ``acos`` would not.
   The paper's eq. 11 prints the numerator as ``d4 - s1 p_x + c1 p_y``, which is ``-cos theta5``
   (it contradicts its own eqs 8 and 10); we use eqs 8 and 10.
3. theta6 (eqs 12-17): ``theta6 = atan2((-X0y s1 + Y0y c1) / s5, (X0x s1 - Y0x c1) / s5)`` with
   ``X0``, ``Y0`` the base x and y axes seen from frame 6 (the rows of ``R``). At the wrist
   singularity (``|s5| < WRIST_SINGULAR_TOL``: axes 2, 3, 4 and 6 parallel)
   theta6 is free: it is taken from the reference configuration (``q6_ref``, or ``q_ref[5]``
   in :func:`ik_nearest`), as the paper says; theta2-4 then absorb the rest, so the solution
   still reproduces ``T`` exactly.
4. theta3, theta2 (eqs 18-23): the planar 2R arm of joints 2-3 reaching the wrist-1 origin
   ``P14 = (X, Y)`` in the x-y plane of frame 1: ``cos theta3 = (X^2 + Y^2 - a2^2 - a3^2) /
   (2 a2 a3)`` (elbow up / down) and ``theta2 = atan2(Y, X) - atan2(a3 s3, a2 + a3 c3)``. (The
   paper's eq. 21 writes ``atan(-P14z / P14x)``, the form for its own frame figure; the
   quadrant-safe atan2 in our frame 1 is the one above.)
5. theta4 (eq. 24): ``theta4 = theta234 - theta2 - theta3`` with ``theta234`` read from the
   rotation ``R14``.

Angle range (the paper uses ``[0, 2 pi)``): every angle is wrapped to ``(-pi, pi]``, which is
centred on the UR5's home configuration. :func:`ik_nearest` additionally considers every
``+-2 pi`` shifted equivalent inside the joint limits, so all of the +-2 pi range of the UR5's
joints is used.

Unreachable poses raise :class:`UnreachableError` with a ``reason``:

* ``"near_base_axis"``: the wrist centre is closer than d4 = 0.10915 m to the base z axis (no
  shoulder angle exists);
* ``"too_far"``: the wrist-1 origin is farther from the shoulder than ``|a2| + |a3| = 0.81725``
  (for at least one shoulder / wrist branch; the others fail as well);
* ``"too_close"``: on every branch the wrist-1 origin is closer to the shoulder than
  ``|a2| - |a3| = 0.03275`` (kept for completeness: the UR5's offsets make it practically
  impossible, since the two wrist branches put the wrist-1 origin ``2 d5`` apart; a too-close
  branch comes with a reachable or a too-far one);
* ``"joint_limits"``: solutions exist but none is inside the joint limits (:func:`ik_nearest`).

At the exact wrist singularity the solutions form a continuum in theta6; the one with theta6 from
the reference is returned, or, where the elbow cannot reach with that theta6, the one with the
nearest theta6 that reaches (:func:`ik_batch` keeps the reference theta6 and marks the branch
invalid instead). Points exactly on a reach boundary (elbow fully stretched, wrist centre on the
d4 cylinder) are accepted within ``REACH_TOL``; the two branches then coincide and :func:`ik`
keeps one copy.
Near (not at) the wrist singularity theta6 is determined only to about ``1e-16 / |s5|`` rad; on a
fully stretched or folded arm that rounding can move the wrist a hair beyond the reach, so there
theta6 is moved (within that noise) back onto the reachable arc.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from pushgrasp.kinematics.dh import A2, A3, D1, D4, D5, D6, JOINT_LIMITS

#: |sin theta5| below which the wrist is singular and theta6 is taken from a reference.
WRIST_SINGULAR_TOL = 1e-10
#: Slack on the reach conditions (acos arguments up to 1 + REACH_TOL are clipped to 1).
REACH_TOL = 1e-10
#: Below this |sin theta5| a rounding-level change of theta6 may decide the elbow's reach.
NEAR_SINGULAR_S5 = 1e-6
#: A joint angle this far (rad) outside its limit (rounding) counts as on it and is clipped.
LIMIT_TOL = 1e-12
#: Two solutions closer than this (max-abs, rad) are the same solution.
DUPLICATE_TOL = 1e-9

_TWO_PI = 2.0 * math.pi
_A2SQ_A3SQ = A2 * A2 + A3 * A3
_TWO_A2A3 = 2.0 * A2 * A3


class UnreachableError(ValueError):
    """The pose has no inverse-kinematics solution (or none inside the joint limits).

    ``reason`` is one of ``"near_base_axis"``, ``"too_far"``, ``"too_close"``,
    ``"joint_limits"``; the message says which distance failed and by how much.
    """

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    a = math.remainder(a, _TWO_PI)
    return math.pi if a == -math.pi else a


def _check_pose(T: ArrayLike) -> list[list[float]]:
    """The top three rows of a checked pose, as Python floats (cheap: no numpy in the hot path)."""
    try:
        rows = np.asarray(T, dtype=np.float64).tolist()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"pose must be a (4, 4) homogeneous matrix, got {T!r}") from exc
    if len(rows) != 4 or any(not isinstance(r, list) or len(r) != 4 for r in rows):
        raise ValueError(f"pose must be a (4, 4) homogeneous matrix, got {np.shape(T)}")
    if not all(math.isfinite(v) for r in rows for v in r):
        raise ValueError("pose contains NaN or infinity")
    if max(abs(v - e) for v, e in zip(rows[3], (0.0, 0.0, 0.0, 1.0), strict=True)) > 1e-9:
        raise ValueError(f"pose bottom row must be [0, 0, 0, 1], got {rows[3]}")
    rows = rows[:3]
    (a, b, c, _), (d, e, f, _), (g, h, i, _) = rows
    err = max(
        abs(a * a + d * d + g * g - 1.0),
        abs(b * b + e * e + h * h - 1.0),
        abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h),
        abs(a * c + d * f + g * i),
        abs(b * c + e * f + h * i),
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if err > 1e-6 or det < 0:
        raise ValueError(
            "pose rotation is not a proper rotation matrix (R^T R != I or det R < 0); "
            "re-orthonormalise it before calling ik"
        )
    return rows


def _branches(a: float, tol: float = DUPLICATE_TOL) -> tuple[float, ...]:
    """``(a, -a)`` for an acos result, or ``(a,)`` where both coincide (a within tol of 0, pi)."""
    if a < tol or math.pi - a < tol:
        return (a,)
    return (a, -a)


def _singular_theta6(
    q6_ref: float, wx: float, wy: float, wz: float, c1: float, s1: float, rows: list[list[float]]
) -> float:
    """theta6 at the wrist singularity: ``q6_ref`` if the elbow reaches from there, else the
    nearest theta6 that makes it reach.

    With axes 2, 3, 4 and 6 parallel the wrist-1 origin ``P14 = W + d5 (s6 Ex + c6 Ey)`` runs on
    a circle of radius d5 around the planar wrist centre ``W`` as theta6 turns, so
    ``|P14|^2 = K + rho cos(theta6 - phi)``; the reachable annulus ``(|a2|-|a3|, |a2|+|a3|)``
    gives an interval of ``cos(theta6 - phi)``.
    """
    (r00, r01, _, _), (r10, r11, _, _), (r20, r21, _, _) = rows
    Wx, Wy = c1 * wx + s1 * wy, wz - D1
    Ex = (c1 * r00 + s1 * r10, r20)
    Ey = (c1 * r01 + s1 * r11, r21)
    px, py = Wx * Ex[0] + Wy * Ex[1], Wx * Ey[0] + Wy * Ey[1]
    K = Wx * Wx + Wy * Wy + D5 * D5
    rho = 2.0 * D5 * math.hypot(px, py)
    if rho < 1e-12:  # W at the shoulder: the circle is centred there, theta6 does not matter
        return q6_ref
    phi = math.atan2(px, py)  # |P14|^2 = K + rho cos(theta6 - phi)
    rmin2, rmax2 = (abs(A2) - abs(A3)) ** 2, (abs(A2) + abs(A3)) ** 2
    lo, hi = (rmin2 - K) / rho, (rmax2 - K) / rho
    if lo > 1.0 or hi < -1.0:
        return q6_ref  # no theta6 reaches: the caller reports why
    alpha = math.acos(min(1.0, hi))  # |theta6 - phi| must lie in [alpha, beta]
    beta = math.acos(max(-1.0, lo))
    delta = math.remainder(q6_ref - phi, _TWO_PI)
    mag = min(beta, max(alpha, abs(delta)))
    if mag == abs(delta):
        return q6_ref
    return phi + math.copysign(mag, delta if delta != 0.0 else 1.0)


def _solve(rows: list[list[float]], q6_ref: float) -> list[tuple[float, ...]]:
    """All distinct solutions of eqs 5-24 for the checked pose rows ``rows``."""
    (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz) = rows
    # eqs 5-7: shoulder angle from the wrist centre P05.
    wx, wy = px - D6 * r02, py - D6 * r12
    rxy = math.hypot(wx, wy)
    if rxy < D4 * (1.0 - REACH_TOL):
        raise UnreachableError(
            f"pose unreachable: the wrist centre is {rxy:.4f} m from the base axis, closer than "
            f"d4 = {D4} m (no shoulder angle exists); move the target away from the base axis",
            "near_base_axis",
        )
    phi1 = math.atan2(wy, wx)
    phi2 = math.acos(min(1.0, D4 / rxy))
    sols: list[tuple[float, ...]] = []
    failures: list[tuple[str, float]] = []  # elbow failures (reason, distance) per branch
    for p2 in _branches(phi2):
        t1 = phi1 + p2 + 0.5 * math.pi
        s1, c1 = math.sin(t1), math.cos(t1)
        # eqs 8-11: wrist angle. cos theta5 from eq. 11; |sin theta5| from the base axes seen
        # from frame 6 (eqs 14-16: u = s5 c6, v = -s5 s6), so theta5 = +-atan2(|s5|, c5) stays
        # accurate next to the singularity, where acos(c5) would lose half the digits.
        c5 = s1 * r02 - c1 * r12
        u = s1 * r00 - c1 * r10
        v = s1 * r01 - c1 * r11
        abs_s5 = math.hypot(u, v)
        a5 = math.atan2(abs_s5, c5)
        wrist_singular = abs_s5 < WRIST_SINGULAR_TOL
        wrist_branches = ((0.0 if c5 > 0 else math.pi),) if wrist_singular else (a5, -a5)
        for t5 in wrist_branches:
            if wrist_singular:
                t6 = _singular_theta6(q6_ref, wx, wy, pz - D6 * r22, c1, s1, rows)
                s5 = 0.0
            else:
                s5 = abs_s5 if t5 > 0 else -abs_s5
                t6 = math.atan2(-v / s5, u / s5)  # eq. 17
            c5 = math.cos(t5)
            reached = False
            for retry in (False, True):
                s6, c6 = math.sin(t6), math.cos(t6)
                # wrist-1 origin: P04 = P05 + d5 (s6 x + c6 y), then in frame 1 (planar X, Y).
                qx = wx + D5 * (s6 * r00 + c6 * r01)
                qy = wy + D5 * (s6 * r10 + c6 * r11)
                X = c1 * qx + s1 * qy
                Y = pz - D6 * r22 + D5 * (s6 * r20 + c6 * r21) - D1
                # eqs 18-20: elbow.
                d2 = X * X + Y * Y
                c3 = (d2 - _A2SQ_A3SQ) / _TWO_A2A3
                reached = -1.0 - REACH_TOL <= c3 <= 1.0 + REACH_TOL
                if reached:
                    break
                if not retry and not wrist_singular and abs_s5 < NEAR_SINGULAR_S5:
                    # theta6 is only known to ~eps / |s5| here: move it within that noise onto
                    # the reachable arc if that is what rounding took it off
                    t6_reach = _singular_theta6(t6, wx, wy, pz - D6 * r22, c1, s1, rows)
                    if abs(math.remainder(t6_reach - t6, _TWO_PI)) * abs_s5 < 1e-13:
                        t6 = t6_reach
                        continue
                failures.append(("too_far" if c3 > 0 else "too_close", math.sqrt(d2)))
                break
            if not reached:
                continue
            # theta234 from R14's first column: w = R (c5 c6, -c5 s6, -s5).
            k1, k2 = c5 * c6, -c5 * s6
            w0 = r00 * k1 + r01 * k2 - r02 * s5
            w1 = r10 * k1 + r11 * k2 - r12 * s5
            w2 = r20 * k1 + r21 * k2 - r22 * s5
            t234 = math.atan2(w2, c1 * w0 + s1 * w1)
            a3 = math.acos(min(1.0, max(-1.0, c3)))
            for t3 in _branches(a3):
                # eqs 21-23
                t2 = math.atan2(Y, X) - math.atan2(A3 * math.sin(t3), A2 + A3 * math.cos(t3))
                # eq. 24
                t4 = t234 - t2 - t3
                sols.append((_wrap(t1), _wrap(t2), _wrap(t3), _wrap(t4), _wrap(t5), _wrap(t6)))
    if not sols:
        far = [d for r, d in failures if r == "too_far"]
        reason = "too_far" if far else "too_close"
        if far:
            dist = min(far)
            msg = (
                f"pose unreachable: the wrist is {dist:.4f} m from the shoulder, beyond the arm's "
                f"reach |a2| + |a3| = {abs(A2) + abs(A3):.5f} m; bring the target closer"
            )
        else:
            dist = max(d for _, d in failures)
            msg = (
                f"pose unreachable: the wrist is {dist:.4f} m from the shoulder, closer than "
                f"|a2| - |a3| = {abs(A2) - abs(A3):.5f} m; move the target away from the shoulder"
            )
        raise UnreachableError(msg, reason)
    return sols


def ik(T: np.ndarray, q6_ref: float = 0.0) -> np.ndarray:
    """Every IK solution of pose ``T`` (4, 4) of ``tool0`` in ``base``, shape (n, 6), n <= 8.

    Angles in (-pi, pi]; at singular poses coinciding branches are returned once. At the wrist
    singularity theta6 = ``q6_ref`` (wrapped) where the elbow reaches with it. Raises
    :class:`UnreachableError` if there is no solution. Order: shoulder branch (+, -) x wrist
    branch (+theta5, -theta5) x elbow (+theta3, -theta3).
    """
    return np.array(_solve(_check_pose(T), _wrap(float(q6_ref))))


def _nearest_angle(a: float, ref: float, lo: float, hi: float) -> float | None:
    """The ``a + 2 pi k`` inside ``[lo, hi]`` nearest to ``ref``, or None.

    A value outside a limit by at most ``LIMIT_TOL`` (rounding) is clipped onto it."""
    c = ref + math.remainder(a - ref, _TWO_PI)
    if c > hi + LIMIT_TOL:
        c -= _TWO_PI * math.ceil((c - hi - LIMIT_TOL) / _TWO_PI)
    elif c < lo - LIMIT_TOL:
        c += _TWO_PI * math.ceil((lo - LIMIT_TOL - c) / _TWO_PI)
    if lo - LIMIT_TOL <= c <= hi + LIMIT_TOL:
        return min(hi, max(lo, c))
    return None


def nearest_equivalent(
    q: np.ndarray, q_ref: np.ndarray, limits: np.ndarray = JOINT_LIMITS
) -> np.ndarray | None:
    """Per joint, the ``q + 2 pi k`` nearest to ``q_ref`` inside ``limits`` (6, 2); None if some
    joint has no equivalent inside its limits."""
    out = [
        _nearest_angle(a, r, lo, hi)
        for a, r, (lo, hi) in zip(
            np.asarray(q, float).tolist(),
            np.asarray(q_ref, float).tolist(),
            np.asarray(limits, float).tolist(),
            strict=True,
        )
    ]
    return None if any(c is None for c in out) else np.array(out)


def ik_nearest(
    T: np.ndarray,
    q_ref: np.ndarray,
    limits: np.ndarray = JOINT_LIMITS,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """The IK solution of ``T`` closest to ``q_ref`` in joint space, inside ``limits`` (6, 2).

    Every solution and each of its per-joint ``+-2 pi`` equivalents inside the limits is
    considered; the distance is ``sum(weights * (q - q_ref)^2)`` (weights default to 1). At the
    wrist singularity theta6 is taken from ``q_ref``. Raises :class:`UnreachableError`.
    """
    q_ref = np.asarray(q_ref, dtype=np.float64)
    if q_ref.shape != (6,) or not np.all(np.isfinite(q_ref)):
        raise ValueError(f"q_ref must be 6 finite joint angles, got {q_ref!r}")
    limits = np.asarray(limits, dtype=np.float64)
    if limits.shape != (6, 2) or np.any(limits[:, 0] > limits[:, 1]):
        raise ValueError(
            f"limits must be (6, 2) [lower, upper] rows with lower <= upper, got {limits.tolist()}"
        )
    w = [1.0] * 6 if weights is None else [float(x) for x in np.broadcast_to(weights, (6,))]
    ref = q_ref.tolist()
    lims = limits.tolist()
    best, best_cost = None, math.inf
    for s in ik(T, q6_ref=ref[5]).tolist():
        cand = []
        cost = 0.0
        for a, r, (lo, hi), wj in zip(s, ref, lims, w, strict=True):
            c = _nearest_angle(a, r, lo, hi)
            if c is None:
                break
            cand.append(c)
            cost += wj * (c - r) ** 2
        else:
            if cost < best_cost:
                best, best_cost = cand, cost
    if best is None:
        raise UnreachableError(
            "pose reachable but every IK solution violates the joint limits "
            f"{limits.tolist()}; choose another orientation or widen the limits",
            "joint_limits",
        )
    return np.array(best)


def ik_batch(Ts: np.ndarray, q6_ref: float | np.ndarray = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`ik` for poses ``Ts`` (N, 4, 4).

    Returns ``(solutions (N, 8, 6), valid (N, 8))`` in the branch order of :func:`ik`; invalid
    entries are NaN. Duplicates at singular poses are kept (both branches marked valid). The
    rotation parts are not checked for orthonormality (call :func:`ik` for checked input).
    """
    Ts = np.asarray(Ts, dtype=np.float64)
    if Ts.ndim != 3 or Ts.shape[1:] != (4, 4):
        raise ValueError(f"Ts must have shape (N, 4, 4), got {Ts.shape}")
    N = Ts.shape[0]
    q6r = np.broadcast_to(np.asarray(q6_ref, dtype=np.float64), (N,))
    R = Ts[:, :3, :3]
    r00, r01, r02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    r10, r11, r12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    r20, r21, r22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    px, py, pz = Ts[:, 0, 3], Ts[:, 1, 3], Ts[:, 2, 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        wx, wy = px - D6 * r02, py - D6 * r12
        rxy = np.hypot(wx, wy)
        ok1 = rxy >= D4 * (1.0 - REACH_TOL)
        phi2 = np.arccos(np.minimum(1.0, D4 / rxy))
        phi1 = np.atan2(wy, wx)
        # shape (N, 2): shoulder branch
        t1 = phi1[:, None] + np.stack([phi2, -phi2], axis=1) + 0.5 * math.pi
        s1, c1 = np.sin(t1), np.cos(t1)
        c5 = s1 * r02[:, None] - c1 * r12[:, None]
        u = s1 * r00[:, None] - c1 * r10[:, None]
        v = s1 * r01[:, None] - c1 * r11[:, None]
        abs_s5 = np.hypot(u, v)
        singular2 = abs_s5 < WRIST_SINGULAR_TOL
        a5 = np.where(singular2, np.where(c5 > 0, 0.0, math.pi), np.atan2(abs_s5, c5))
        # shape (N, 2, 2): shoulder x wrist
        t5 = np.stack([a5, -a5], axis=2)
        singular = np.broadcast_to(singular2[..., None], t5.shape)
        s5 = np.where(singular, 0.0, np.stack([abs_s5, -abs_s5], axis=2))
        c5b = np.cos(t5)
        s5safe = np.where(singular, 1.0, s5)
        t6 = np.where(
            singular, q6r[:, None, None], np.atan2(-v[:, :, None] / s5safe, u[:, :, None] / s5safe)
        )
        s6, c6 = np.sin(t6), np.cos(t6)
        s1b, c1b = s1[:, :, None], c1[:, :, None]

        def col(a: np.ndarray) -> np.ndarray:
            return a[:, None, None]

        qx = col(wx) + D5 * (s6 * col(r00) + c6 * col(r01))
        qy = col(wy) + D5 * (s6 * col(r10) + c6 * col(r11))
        qz = col(pz - D6 * r22 - D1) + D5 * (s6 * col(r20) + c6 * col(r21))
        X = c1b * qx + s1b * qy
        Y = qz
        k1, k2 = c5b * c6, -c5b * s6
        w0 = col(r00) * k1 + col(r01) * k2 - col(r02) * s5
        w1 = col(r10) * k1 + col(r11) * k2 - col(r12) * s5
        w2 = col(r20) * k1 + col(r21) * k2 - col(r22) * s5
        t234 = np.atan2(w2, c1b * w0 + s1b * w1)
        c3 = (X * X + Y * Y - _A2SQ_A3SQ) / _TWO_A2A3
        ok3 = np.abs(c3) <= 1.0 + REACH_TOL
        a3 = np.arccos(np.clip(c3, -1.0, 1.0))
        # shape (N, 2, 2, 2): shoulder x wrist x elbow
        t3 = np.stack([a3, -a3], axis=3)
        t2 = np.atan2(Y, X)[..., None] - np.atan2(A3 * np.sin(t3), A2 + A3 * np.cos(t3))
        t4 = t234[..., None] - t2 - t3
        shape = (N, 2, 2, 2)
        sol = np.stack(
            [
                np.broadcast_to(t1[:, :, None, None], shape),
                t2,
                t3,
                t4,
                np.broadcast_to(t5[..., None], shape),
                np.broadcast_to(t6[..., None], shape),
            ],
            axis=-1,
        ).reshape(N, 8, 6)
        valid = np.broadcast_to((ok1[:, None, None] & ok3)[..., None], shape).reshape(N, 8)
        sol = np.remainder(sol + math.pi, _TWO_PI) - math.pi
        sol = np.where(sol == -math.pi, math.pi, sol)
        sol[~valid] = np.nan
    return sol, valid
