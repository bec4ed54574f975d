"""The hardware contract, implemented by the simulation (hal.sim) and the real cell (hal.real).

Everything above ``hal/`` (``control``, ``perception``, ``workcell``, ``learning``) speaks only to
these classes, so a real robot is a config change, never a code change: the devices (``Arm``,
``Gripper``, ``Camera``), the data they exchange, and the ``Scene`` protocol of a simulated
cell's objects (the real cell has none: its operator spreads the objects).

Conventions (docs/ARCHITECTURE.md): SI units; the robot frame is the UR controller's ``base`` frame
(URDF ``base``); poses are float64 4x4 homogeneous matrices; joint vectors have shape (6,).

Devices are context managers::

    with world.arm as arm:      # connect() ... disconnect()
        arm.execute(trajectory)
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


class HardwareError(RuntimeError):
    """Base of every error a device raises; the message says what failed and what to do."""


class HardwareTimeout(HardwareError):
    """A device did not answer, or a motion did not finish, within its time bound."""


class ContactStop(HardwareTimeout):
    """A motion run with ``stop_on_contact`` met resistance and stopped short of its end; the
    arm holds where it stopped. A ``HardwareTimeout``: the motion did not finish."""


class ProtectiveStop(HardwareError):
    """The robot is in a protective or emergency stop (or not running a program).

    No further command is sent until the user clears the stop on the robot and calls
    ``clear_protective_stop()`` on the arm.
    """


class OutOfWorkspace(HardwareError):
    """A target (Cartesian or joint) lies outside the configured safe region; nothing was sent."""


class NotConnected(HardwareError):
    """A device was used before ``connect()`` or after ``disconnect()``."""


# --------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an undistorted image, pixels: ``K = [[fx,0,cx],[0,fy,cy],[0,0,1]]``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width} x {self.height}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )


@dataclass(frozen=True)
class RGBDFrame:
    """One aligned colour + depth capture.

    ``color``: (H, W, 3) uint8 RGB. ``depth``: (H, W) float32 metres along the optical axis
    (z in the OpenCV camera frame: x right, y down, z forward); 0 or NaN where unknown.
    ``T_base_cam``: pose of the OpenCV camera frame in the robot base frame.
    """

    color: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    T_base_cam: np.ndarray
    timestamp: float = 0.0
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.color.shape != (h, w, 3) or self.color.dtype != np.uint8:
            raise ValueError(
                f"color must be ({h}, {w}, 3) uint8, got {self.color.shape} {self.color.dtype}"
            )
        if self.depth.shape != (h, w) or self.depth.dtype != np.float32:
            raise ValueError(
                f"depth must be ({h}, {w}) float32 metres, "
                f"got {self.depth.shape} {self.depth.dtype}"
            )
        if np.shape(self.T_base_cam) != (4, 4):
            raise ValueError(f"T_base_cam must be 4x4, got shape {np.shape(self.T_base_cam)}")


@runtime_checkable
class JointTrajectory(Protocol):
    """A time-parametrised joint path, as made by ``kinematics.trajectory``."""

    @property
    def duration(self) -> float:  # seconds
        ...

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each shape (6,), at time ``t`` (clamped to [0, duration])."""
        ...


@runtime_checkable
class SampledTrajectory(JointTrajectory, Protocol):
    """A ``JointTrajectory`` that also samples itself on a grid in one vectorised call
    (``kinematics.trajectory.Trajectory``)."""

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t (K,), q (K, 6), qd (K, 6), qdd (K, 6))`` every ``dt`` s, both ends included."""
        ...


@dataclass(frozen=True)
class MotionEvent:
    """A device command that ended, as a simulated cell reports it to its motion listeners:
    ``device`` ``"arm"`` (``command`` ``"execute"``) or ``"gripper"`` (``"open"``, ``"close"``);
    ``error`` the exception the command raised (e.g. ``ContactStop``), None when it finished."""

    device: str
    command: str
    error: BaseException | None = None


# --------------------------------------------------------------------------------------------
# Devices
# --------------------------------------------------------------------------------------------


class Device(abc.ABC):
    """Connect / disconnect and context-manager use, shared by every device."""

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the device; idempotent."""

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Release the device; idempotent, never raises for an already closed device."""

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()


class Arm(Device):
    """A 6-joint UR5 arm."""

    @abc.abstractmethod
    def joint_positions(self) -> np.ndarray:
        """Measured joint angles (6,), rad."""

    @abc.abstractmethod
    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities (6,), rad/s."""

    @abc.abstractmethod
    def tcp_pose(self) -> np.ndarray:
        """Measured pose of the flange frame ``tool0`` in ``base`` (4x4). Tool offsets
        (RG2 fingertips) are applied by ``control``, not here."""

    @abc.abstractmethod
    def execute(self, trajectory: JointTrajectory, stop_on_contact: bool = False) -> None:
        """Track ``trajectory`` and return when it is finished and the arm has settled.

        ``stop_on_contact``: a guarded move (a descent onto clutter): stop where the arm is as
        soon as the tool meets more than the device's contact force threshold and raise
        ``ContactStop``; a device whose threshold is 0 (off) runs it as an ordinary motion.

        Raises ``OutOfWorkspace`` before moving if any sample violates the joint limits,
        ``HardwareTimeout`` if the motion does not complete, ``ProtectiveStop`` on a stop."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Decelerate to standstill now."""


class Gripper(Device):
    """A parallel-jaw gripper (RG2: stroke 0-0.110 m, force 3-40 N)."""

    max_width: float = 0.110
    min_force: float = 3.0
    max_force: float = 40.0

    @abc.abstractmethod
    def open(self, width: float | None = None) -> None:
        """Open the fingers to ``width`` metres (default: fully open) and wait until done."""

    @abc.abstractmethod
    def close(self, force: float | None = None) -> float:
        """Close with ``force`` newtons (clipped to the gripper's range); return the final width."""

    @abc.abstractmethod
    def width(self) -> float:
        """Current opening between the fingers, metres."""

    @abc.abstractmethod
    def grasp_detected(self) -> bool:
        """True if the fingers stopped on an object (width above the closed width, eq. 42)."""


class Camera(Device):
    """A fixed RGB-D camera (D435: 640 x 480)."""

    @property
    @abc.abstractmethod
    def intrinsics(self) -> CameraIntrinsics: ...

    @property
    @abc.abstractmethod
    def pose(self) -> np.ndarray:
        """``T_base_cam``: the OpenCV camera frame in the robot base frame (4x4)."""

    @abc.abstractmethod
    def read(self) -> RGBDFrame:
        """Capture one aligned RGB-D frame."""


# --------------------------------------------------------------------------------------------
# Scene (simulation only)
# --------------------------------------------------------------------------------------------


@runtime_checkable
class SceneSampler(Protocol):
    """How a scene reset arranges its objects (``hal.sim.samplers``: ``RandomDrop``,
    ``BorderDrop``, ``PackedGrid``, ``TestCase``), built and validated once from the scenario.

    ``draw(rng, workspace)`` returns the objects (``hal.sim.objects.ObjectSpec``) at their start
    poses, drawn from the ``numpy.random.Generator`` in a fixed order; ``dropped``: the scene
    drops them into place (else they start where they are); ``checked``: a bad arrangement is
    the arrangement's error (a test case). ``objects``: the fixed objects of a test case (None
    where they are drawn)."""

    @property
    def n_objects(self) -> int: ...

    @property
    def objects(self) -> Sequence[Any] | None: ...

    @property
    def dropped(self) -> bool: ...

    @property
    def checked(self) -> bool: ...

    def draw(self, rng: Any, workspace: Any = None) -> list[Any]: ...

    def resized(self, n_objects: int) -> SceneSampler:
        """The same sampler for ``n_objects`` objects (a test case: itself)."""
        ...

    def placing(self, objects: Sequence[Any]) -> SceneSampler:
        """A test case of exactly ``objects``."""
        ...


@runtime_checkable
class Scene(Protocol):
    """The objects of a simulated cell, as the workcell resets, counts and edits them
    (``hal.sim.scene.Scene``). Objects are named; "in the workspace" means the object's centre
    lies over the workspace square, above the table and below the workspace ceiling."""

    def reset(self, sampler: SceneSampler | int, rng: Any = None) -> None:
        """Make a new scene with ``sampler`` (a number ``n``: ``n`` random training blocks) from
        ``rng`` (a ``numpy.random.Generator``; None: the scene's own) and let it settle."""
        ...

    def place(self, specs: Sequence[Any]) -> None:
        """Place exactly ``specs`` (a test case's objects) at their poses and let them settle."""
        ...

    def count_in_workspace(self) -> int:
        """How many objects lie in the workspace."""
        ...

    def in_workspace(self) -> list[str]:
        """Names of the objects in the workspace."""
        ...

    def objects_out(self) -> list[str]:
        """Names of the objects in the scene but outside the workspace (pushed or knocked out)."""
        ...

    def watch_lifts(self) -> None:
        """Start recording which objects rise ``lifted_height`` above the table."""
        ...

    def lifted_since_watch(self) -> list[str]:
        """Stop the record of ``watch_lifts``; names of the objects lifted since it began."""
        ...

    def remove(self, name: str) -> None:
        """Take object ``name`` out of the scene (a grasp picked it)."""
        ...

    def remove_lifted(self) -> int:
        """Take out every object held above the table; how many were."""
        ...

    def check_fault(self) -> str | None:
        """A description of a simulation fault, or None."""
        ...

    def recover(self) -> str | None:
        """Rebuild the scene the way it was last made after a fault; the fault recovered from."""
        ...
