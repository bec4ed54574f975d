"""Joint-space trajectories for the UR5 (paper section 3.2.5, eqs 30-32), behind one small type.

* :func:`quintic`: the fifth-order polynomial of eqs 30-32 for every joint at once, for arbitrary
  boundary positions, velocities and accelerations over a given duration.
* :func:`plan_ruckig`: a time-optimal, time-synchronised (all joints start and finish together),
  jerk-limited 6-joint trajectory computed by Ruckig under :class:`JointLimits`.

Both return a :class:`Trajectory` (``duration``, ``at(t) -> (q, qd, qdd)``, ``sample(dt)``), which
satisfies ``hal.interfaces.JointTrajectory``; ``at`` clamps ``t`` to ``[0, duration]``.

Choices where the paper is silent: the quintic is evaluated in normalised time ``tau = t / T``,
from the nearer end (better conditioned than raw powers of ``t``;
:attr:`QuinticTrajectory.coefficients` gives the ``c_0 .. c_5`` of eq. 30). Default limits:
the UR5 joint speed limit pi rad/s, the URScript ``movej`` default acceleration 1.4 rad/s^2, and
a jerk of 14 rad/s^3 (acceleration ramps in 0.1 s); all three are per-joint configurable.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import ruckig

DOF = 6

Vector = np.ndarray | Sequence[float] | float


def _vec(name: str, value: object, positive: bool = False) -> np.ndarray:
    """``value`` as a finite float64 (6,) array (a scalar is broadcast), or a clear ValueError."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or {DOF} numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(DOF, arr)
    elif arr.shape != (DOF,):
        raise ValueError(f"{name} must be a number or {DOF} numbers, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and not (arr > 0).all():
        raise ValueError(f"{name} must be > 0 for every joint, got {arr.tolist()}")
    return arr


class Trajectory(abc.ABC):
    """A time-parametrised 6-joint path starting at ``t = 0``."""

    @property
    @abc.abstractmethod
    def duration(self) -> float:
        """Length in seconds."""

    @abc.abstractmethod
    def _eval(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State at ``0 <= t <= duration``."""

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)``, each (6,), at time ``t`` clamped to ``[0, duration]``."""
        t = float(t)
        if math.isnan(t):
            raise ValueError("trajectory time t is NaN")
        return self._eval(min(max(t, 0.0), self.duration))

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample every ``dt`` seconds, always including both ends.

        Returns ``(t (K,), q (K, 6), qd (K, 6), qdd (K, 6))``.
        """
        dt = float(dt)
        if not dt > 0 or not math.isfinite(dt):
            raise ValueError(f"sample period dt must be a positive number of seconds, got {dt}")
        n = int(math.floor(self.duration / dt + 1e-9))
        t = np.arange(n + 1) * dt
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        else:
            t[-1] = min(t[-1], self.duration)
        q, qd, qdd = self._eval_many(t)
        return t, q, qd, qdd

    def _eval_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = [self._eval(float(ti)) for ti in t]
        q, qd, qdd = (np.array([o[k] for o in out]).reshape(len(t), DOF) for k in range(3))
        return q, qd, qdd

    @property
    def start(self) -> np.ndarray:
        """Joint positions at ``t = 0``."""
        return self.at(0.0)[0]

    @property
    def end(self) -> np.ndarray:
        """Joint positions at ``t = duration``."""
        return self.at(self.duration)[0]


def _quintic_coefficients(
    p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, v1: np.ndarray, a0: np.ndarray, a1: np.ndarray
) -> np.ndarray:
    """Coefficients (6, joints) on tau in [0, 1] for normalised boundary values (v, a scaled by
    T, T^2): the unique quintic with those six conditions (eqs 30-32 with t = tau T)."""
    h = p1 - p0
    return np.stack(
        [
            p0,
            v0,
            0.5 * a0,
            10 * h - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
            -15 * h + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
            6 * h - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1,
        ]
    )


def _horner(b: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    b0, b1, b2, b3, b4, b5 = b
    q = b0 + x * (b1 + x * (b2 + x * (b3 + x * (b4 + x * b5))))
    dq = b1 + x * (2 * b2 + x * (3 * b3 + x * (4 * b4 + x * 5 * b5)))
    ddq = 2 * b2 + x * (6 * b3 + x * (12 * b4 + x * 20 * b5))
    return q, dq, ddq


class QuinticTrajectory(Trajectory):
    """Per-joint fifth-order polynomial (eq. 30) with its derivatives (eqs 31-32).

    Evaluated from the nearer end: the first half from ``t = 0``, the second half as the same
    polynomial expanded about ``t = T`` (coefficients of the time-reversed problem), so both
    boundary states are reproduced to rounding whatever the duration.
    """

    def __init__(self, b: np.ndarray, b_reverse: np.ndarray, duration: float) -> None:
        self._b = b  # (6 coefficients, 6 joints) in tau = t / T
        self._br = b_reverse  # the same polynomial in s = 1 - tau
        self._T = duration

    @property
    def duration(self) -> float:
        return self._T

    @property
    def coefficients(self) -> np.ndarray:
        """``c_0 .. c_5`` of eq. 30 in seconds, shape (6 coefficients, 6 joints)."""
        return self._b / (self._T ** np.arange(6))[:, None]

    def _eval(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = self._eval_many(np.array([t]))
        return q[0], qd[0], qdd[0]

    def _eval_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self._T
        tau = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)[:, None]
        q, dq, ddq = _horner(self._b, tau)
        qr, dqr, ddqr = _horner(self._br, 1.0 - tau)
        late = tau > 0.5
        q = np.where(late, qr, q)
        dq = np.where(late, -dqr, dq)
        ddq = np.where(late, ddqr, ddq)
        return q, dq / T, ddq / (T * T)


def quintic(
    q0: Vector,
    q1: Vector,
    duration: float,
    qd0: Vector = 0.0,
    qd1: Vector = 0.0,
    qdd0: Vector = 0.0,
    qdd1: Vector = 0.0,
) -> QuinticTrajectory:
    """The quintic of eqs 30-32 from ``(q0, qd0, qdd0)`` at ``t = 0`` to ``(q1, qd1, qdd1)`` at
    ``t = duration``, for all six joints at once (scalars broadcast to every joint)."""
    T = float(duration)
    if not T > 0 or not math.isfinite(T):
        raise ValueError(f"quintic duration must be a positive number of seconds, got {duration}")
    p0, p1 = _vec("q0", q0), _vec("q1", q1)
    v0, v1 = _vec("qd0", qd0) * T, _vec("qd1", qd1) * T
    a0, a1 = _vec("qdd0", qdd0) * T * T, _vec("qdd1", qdd1) * T * T
    forward = _quintic_coefficients(p0, p1, v0, v1, a0, a1)
    reverse = _quintic_coefficients(p1, p0, -v1, -v0, a1, a0)
    return QuinticTrajectory(forward, reverse, T)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint kinematic limits for :func:`plan_ruckig` (a float applies to every joint)."""

    max_velocity: float | tuple[float, ...] = math.pi  # rad/s (UR5 joint speed limit)
    max_acceleration: float | tuple[float, ...] = 1.4  # rad/s^2 (URScript movej default)
    max_jerk: float | tuple[float, ...] = 14.0  # rad/s^3

    def __post_init__(self) -> None:
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            _vec(f"JointLimits.{name}", getattr(self, name), positive=True)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(velocity, acceleration, jerk)`` limits as (6,) arrays."""
        return (
            _vec("max_velocity", self.max_velocity),
            _vec("max_acceleration", self.max_acceleration),
            _vec("max_jerk", self.max_jerk),
        )


class RuckigTrajectory(Trajectory):
    """A jerk-limited trajectory computed by Ruckig."""

    def __init__(self, traj: ruckig.Trajectory, limits: JointLimits) -> None:
        self._traj = traj
        self._duration = float(traj.duration)
        self.limits = limits

    @property
    def duration(self) -> float:
        return self._duration

    def _eval(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = self._traj.at_time(t)
        return np.array(q), np.array(qd), np.array(qdd)


def plan_ruckig(
    q0: Vector,
    q1: Vector,
    limits: JointLimits | None = None,
    qd0: Vector = 0.0,
    qd1: Vector = 0.0,
    qdd0: Vector = 0.0,
    qdd1: Vector = 0.0,
    min_duration: float = 0.0,
) -> RuckigTrajectory:
    """Time-optimal, time-synchronised, jerk-limited trajectory from ``q0`` to ``q1`` (Ruckig).

    Every joint starts and ends together; sampled velocity, acceleration and jerk stay within
    ``limits`` (default :class:`JointLimits`). ``min_duration`` stretches short moves.
    """
    limits = JointLimits() if limits is None else limits
    vmax, amax, jmax = limits.arrays()
    inp = ruckig.InputParameter(DOF)
    inp.current_position = _vec("q0", q0).tolist()
    inp.current_velocity = _vec("qd0", qd0).tolist()
    inp.current_acceleration = _vec("qdd0", qdd0).tolist()
    inp.target_position = _vec("q1", q1).tolist()
    inp.target_velocity = _vec("qd1", qd1).tolist()
    inp.target_acceleration = _vec("qdd1", qdd1).tolist()
    inp.max_velocity = vmax.tolist()
    inp.max_acceleration = amax.tolist()
    inp.max_jerk = jmax.tolist()
    if min_duration:
        if not min_duration > 0 or not math.isfinite(min_duration):
            raise ValueError(f"min_duration must be a positive number of seconds: {min_duration}")
        inp.minimum_duration = float(min_duration)
    traj = ruckig.Trajectory(DOF)
    try:
        result = ruckig.Ruckig(DOF).calculate(inp, traj)
    except RuntimeError as exc:  # ruckig raises RuckigError (a RuntimeError) on bad input
        raise ValueError(f"Ruckig could not plan from {q0} to {q1} under {limits}: {exc}") from exc
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise ValueError(
            f"Ruckig could not plan from {q0} to {q1} under {limits}: {result}; check that the "
            "boundary velocities and accelerations are within the limits"
        )
    return RuckigTrajectory(traj, limits)
