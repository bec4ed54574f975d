"""The simulated UR5, RG2 and D435 behind ``pushgrasp.hal.interfaces``.

All three act on one ``physics.SimPhysics`` (a ``SimWorld``); motion is simulated by stepping its
physics, so a ``SimArm.execute`` returns after the simulated motion is done (much faster than real
time). Every arm motion and gripper command ends with a ``MotionEvent`` to the world's
``motion_listeners`` (what a measurement of a primitive's phases hooks into).

Arm control (chosen by measured tracking error, see ``ArmConfig.controller``): computed torque at
the physics rate, tau = M(q) (qdd_d + Kp (q_d - q) + Kd (qd_d - qd)) + C(q, qd) qd + G(q) + f_v qd,
i.e. the inverse dynamics of eq. 29 as feed-forward plus a PD loop on the tracking error, with the
simulator's own M, C, G (same URDF as Pinocchio's, plus the gripper and the rotor armature) and
torques clipped to the UR5's joint torque limits. The PD-plus-gravity alternative
(``controller="pd_gravcomp"``) is kept for comparison.

Devices are connected when the world is built (a simulator has nothing to open); ``disconnect()``
makes further use raise ``NotConnected`` as on the real cell.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import mujoco
import numpy as np

from pushgrasp.hal.camera_pose import load_camera_pose
from pushgrasp.hal.interfaces import (
    Arm,
    Camera,
    CameraIntrinsics,
    ContactStop,
    Gripper,
    HardwareError,
    HardwareTimeout,
    JointTrajectory,
    MotionEvent,
    NotConnected,
    OutOfWorkspace,
    RGBDFrame,
    SampledTrajectory,
)
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.sim.model import ARM_JOINTS, CAMERA_NAME
from pushgrasp.hal.sim.physics import SimPhysics

T = TypeVar("T")


class CameraWorld(Protocol):
    """What :class:`SimCamera` reads of its world: a ``SimPhysics`` or a copy of its state."""

    @property
    def cfg(self) -> SimConfig: ...

    @property
    def model(self) -> mujoco.MjModel: ...

    @property
    def data(self) -> mujoco.MjData: ...

    @property
    def camera_id(self) -> int: ...

    def sync(self) -> None:
        """Bring derived quantities (camera poses) up to date with the state."""
        ...


W = TypeVar("W", SimPhysics, CameraWorld)


@dataclass(frozen=True)
class TrackingReport:
    """How well the last ``SimArm.execute`` followed its trajectory.

    ``max_joint_error``: max over time and joints of |q - q_d| (rad) while the trajectory ran;
    ``max_tcp_error``: max distance (m) between the fingertip centre at q and at q_d (exact
    kinematics, sampled at 125 Hz); ``final_joint_error``: |q - q_end| max after settling;
    ``duration``: the trajectory's duration (s); ``settle_time``: simulated time spent settling
    afterwards (s).
    """

    max_joint_error: float
    max_tcp_error: float
    final_joint_error: float
    duration: float
    settle_time: float
    steps: int


class _SimDevice(Generic[W]):
    def __init__(self, world: W) -> None:
        self._world = world
        self._connected = True

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    def _require(self) -> None:
        if not self._connected:
            raise NotConnected(f"{type(self).__name__} is disconnected; call connect() first")

    def _reported(self: _SimDevice[SimPhysics], device: str, command: str,
                  run: Callable[[], T]) -> T:
        """``run()``, then a ``MotionEvent`` to the world's motion listeners (with the error it
        raised, if any, which is raised on)."""
        try:
            result = run()
        except BaseException as exc:
            self._world.notify_motion(MotionEvent(device, command, exc))
            raise
        self._world.notify_motion(MotionEvent(device, command))
        return result


def _samples(trajectory: JointTrajectory, duration: float, dt: float, n: int
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) at t_k = min(k dt, duration), k = 0..n, each (n + 1, 6)."""
    if isinstance(trajectory, SampledTrajectory):  # vectorised, same grid
        t, q, qd, qdd = trajectory.sample(dt)
        if len(t) == n + 1 and np.shape(q) == (n + 1, 6):
            return np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)
    out = np.empty((3, n + 1, 6))
    for k in range(n + 1):
        out[:, k] = trajectory.at(min(k * dt, duration))
    return out[0], out[1], out[2]


def _tracking_errors(world: SimPhysics, q_d: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """Max joint error (rad) over all steps and max fingertip distance (m) between the desired
    and the reached joints, the latter from exact forward kinematics at 125 Hz (every 4th 2 ms
    step, the UR5 CB3's control rate) and at the step of the largest joint error."""
    if len(q) == 0:
        return 0.0, 0.0
    err = np.abs(q_d - q).max(axis=1)
    worst = int(np.argmax(err))
    idx = np.unique(np.r_[np.arange(0, len(q), 4), len(q) - 1, worst])
    tcp = np.linalg.norm(world.tcp_points(q_d[idx]) - world.tcp_points(q[idx]), axis=1)
    return float(err[worst]), float(tcp.max())


class SimArm(_SimDevice[SimPhysics], Arm):
    """The UR5 in MuJoCo, tracking joint trajectories with computed-torque control."""

    def __init__(self, world: SimPhysics) -> None:
        super().__init__(world)
        self.last_tracking: TrackingReport | None = None
        # the reports of the last executed motions, newest last (a primitive runs several)
        self.tracking_history: deque[TrackingReport] = deque(maxlen=64)

    # -- state ----------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        self._require()
        return self._world.data.qpos[self._world.arm_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        self._require()
        return self._world.data.qvel[self._world.arm_dof].copy()

    def tcp_pose(self) -> np.ndarray:
        """Pose of ``tool0`` in ``base`` (4x4)."""
        self._require()
        w = self._world
        w.sync()
        T = np.eye(4)
        T[:3, :3] = w.data.xmat[w.tool0_id].reshape(3, 3)
        T[:3, 3] = w.data.xpos[w.tool0_id]
        return T

    def fingertip_position(self) -> np.ndarray:
        """Base-frame position of the middle of the RG2 fingertips (the simulator's TCP site)."""
        w = self._world
        w.sync()
        return w.data.site_xpos[w.tcp_site_id].copy()

    @property
    def joint_limits(self) -> np.ndarray:
        """(6, 2) joint position limits (rad) of the simulated arm (the URDF's)."""
        return self._world.model.jnt_range[self._world.arm_joint_ids].copy()

    # -- motion ---------------------------------------------------------------------------
    def execute(self, trajectory: JointTrajectory, stop_on_contact: bool = False) -> None:
        """Track ``trajectory`` at the physics rate, then hold its end until settled.

        Each call ends with a ``MotionEvent("arm", "execute", error)`` to the world's
        ``motion_listeners``.

        ``stop_on_contact`` with ``robot.contact_stop_force > 0``: after each step the net contact
        force on the gripper is read (``SimWorld.gripper_contact_force``); above the threshold
        the arm holds the joints it has reached, settles there and ``ContactStop`` is raised.

        Raises ``OutOfWorkspace`` (nothing moves) if a sample leaves the joint limits,
        ``HardwareTimeout`` if the arm does not settle within ``arm.settle_timeout`` s (simulated)
        after the end (an arm then at rest within ``arm.settle_rest_tolerance`` of the end is
        accepted: a light steady load, not a block), ``SimulationFault`` if the physics diverges."""
        self._reported("arm", "execute", lambda: self._execute(trajectory, stop_on_contact))

    def _execute(self, trajectory: JointTrajectory, stop_on_contact: bool) -> None:
        self._require()
        w = self._world
        duration = float(trajectory.duration)
        if not np.isfinite(duration) or duration < 0:
            raise ValueError(f"trajectory.duration must be a finite number >= 0 s, got {duration}")
        dt = w.model.opt.timestep
        n = int(np.ceil(duration / dt - 1e-9))
        # samples at the step boundaries t_k = k dt (k = 0..n; the last one clamped to the end):
        # step k is controlled with the target at t_k (the state's own time) and its result is
        # compared with the target at t_{k+1}
        q_d, qd_d, qdd_d = _samples(trajectory, duration, dt, n)
        if not (np.all(np.isfinite(q_d)) and np.all(np.isfinite(qd_d))
                and np.all(np.isfinite(qdd_d))):
            raise ValueError("trajectory produced a non-finite sample; check its end points")
        limits = self.joint_limits
        bad = (q_d < limits[:, 0]) | (q_d > limits[:, 1])
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise OutOfWorkspace(
                f"trajectory sample at t={min(k * dt, duration):.3f} s puts {ARM_JOINTS[j]} "
                f"at {q_d[k, j]:.4f} rad, outside its limits [{limits[j, 0]:.4f}, "
                f"{limits[j, 1]:.4f}]; plan a path inside the limits"
            )
        qs = np.empty((n, 6))
        qpos = w.data.qpos
        a = w.cfg.arm
        stop_force = float(w.cfg.contact_stop_force) if stop_on_contact else 0.0
        contact = None
        for k in range(n):
            w.set_arm_target(q_d[k], qd_d[k], qdd_d[k])
            w.step_once()
            qs[k] = qpos[:6]
            if k % 50 == 49:
                w.raise_on_fault()
            if stop_force > 0.0:
                force = w.gripper_contact_force()
                if force > stop_force:
                    contact = (min((k + 1) * dt, duration), force)
                    qs, q_d = qs[:k + 1], np.concatenate([q_d[:k + 1], qpos[None, :6]])
                    break
        max_joint, max_tcp = _tracking_errors(w, q_d[1:], qs)
        # settle on the final sample (where the arm stopped, after a contact)
        w.set_arm_target(q_d[-1].copy(), np.zeros(6), np.zeros(6))
        settle_steps = 0
        max_settle = int(np.ceil(a.settle_timeout / dt))
        while True:
            q = w.data.qpos[w.arm_qpos]
            qd = w.data.qvel[w.arm_dof]
            final = float(np.abs(q_d[-1] - q).max())
            resting = float(np.abs(qd).max()) <= a.settle_velocity
            # after a contact stop the arm rests against the obstacle, short of its hold target
            if resting and (final <= a.settle_tolerance or contact is not None):
                break
            if settle_steps >= max_settle:
                if resting and final <= a.settle_rest_tolerance:
                    break  # at rest a little off target: held by a light load, not blocked
                w.raise_on_fault()
                self._record(TrackingReport(max_joint, max_tcp, final, duration,
                                            settle_steps * dt, n + settle_steps))
                raise HardwareTimeout(
                    f"arm did not settle within {a.settle_timeout} s after the trajectory "
                    f"(joint error {final:.4f} rad, speed {np.abs(qd).max():.3f} rad/s); the arm "
                    "is probably blocked by an object or the table"
                )
            w.step_once()
            settle_steps += 1
        w.raise_on_fault()
        self._record(TrackingReport(max_joint, max_tcp, final, duration, settle_steps * dt,
                                    len(qs) + settle_steps))
        if contact is not None:
            raise ContactStop(f"stopped on contact {contact[0]:.3f} s into a {duration:.3f} s "
                              f"motion: {contact[1]:.1f} N on the gripper (threshold "
                              f"robot.contact_stop_force={stop_force:g} N)")

    def _record(self, report: TrackingReport) -> None:
        self.last_tracking = report
        self.tracking_history.append(report)

    def stop(self) -> None:
        """Hold the current position (a simulated motion never outlives ``execute``)."""
        self._require()
        w = self._world
        w.set_arm_target(w.data.qpos[w.arm_qpos].copy(), np.zeros(6), np.zeros(6))


class SimGripper(_SimDevice[SimPhysics], Gripper):
    """The RG2: two force-limited finger servos, the commanded gap ramped at ``closing_speed``."""

    def __init__(self, world: SimPhysics) -> None:
        super().__init__(world)
        g = world.cfg.gripper
        self.max_width = g.max_width
        self.min_force = g.min_force
        self.max_force = g.max_force
        self._force = g.default_force

    def width(self) -> float:
        self._require()
        return self._world.finger_width

    def grasp_detected(self) -> bool:
        """Eq. 42: success if the fingers stopped apart by more than ``gripper.detect_width``."""
        self._require()
        return self.width() > self._world.cfg.gripper.detect_width

    def open(self, width: float | None = None) -> None:
        """Open to ``width`` (default: fully); ends with a ``MotionEvent("gripper", "open")``."""
        self._reported("gripper", "open", lambda: self._open(width))

    def _open(self, width: float | None) -> None:
        self._require()
        target = self.max_width if width is None else float(width)
        if not np.isfinite(target) or not 0.0 <= target <= self.max_width + 1e-9:
            raise ValueError(f"gripper width must be in [0, {self.max_width}] m, got {width}")
        self._move(target / 2, self._force, stop_on_stall=False)

    def close(self, force: float | None = None) -> float:
        """Close with ``force`` N (default ``gripper.default_force``) until the fingers stall;
        returns the width; ends with a ``MotionEvent("gripper", "close")``."""
        return self._reported("gripper", "close", lambda: self._close(force))

    def _close(self, force: float | None) -> float:
        self._require()
        f = self._world.cfg.gripper.default_force if force is None else float(force)
        if not np.isfinite(f):
            raise ValueError(f"gripper force must be a number of newtons, got {force}")
        f = float(np.clip(f, self.min_force, self.max_force))
        self._force = f
        # command past closed so that the servo saturates at the force limit on an object
        self._move(-0.01, f, stop_on_stall=True)
        return self.width()

    def _move(self, half_target: float, force: float, stop_on_stall: bool) -> None:
        w = self._world
        g = w.cfg.gripper
        w.set_gripper_force(force)
        w.set_gripper_goal(half_target, g.closing_speed / 2)
        dt = w.model.opt.timestep
        max_steps = int(np.ceil(g.settle_timeout / dt))
        still = 0
        for _ in range(max_steps):
            w.step_once()
            q = w.data.qpos[w.finger_qpos]
            v = np.abs(w.data.qvel[w.finger_dof]).max()
            ramp_done = w.gripper_ramp_done()
            if ramp_done and not stop_on_stall and np.abs(q - max(half_target, 0.0)).max() < 5e-4:
                still += v < 0.005
            elif stop_on_stall and v < 0.002 and (ramp_done or self._saturated(force)):
                still += 1
            elif ramp_done and v < 0.001:
                still += 1  # blocked while opening: the RG2 stops where it is
            else:
                still = 0
            if still >= 5:
                break
        else:
            w.raise_on_fault()
            raise HardwareTimeout(f"gripper did not finish moving within {g.settle_timeout} s")
        w.raise_on_fault()

    def _saturated(self, force: float) -> bool:
        w = self._world
        return bool(np.all(np.abs(w.data.actuator_force[w.finger_act]) >= 0.9 * force))


def _headless() -> bool:
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _preload_triton() -> None:
    """Load triton's native library (if installed) before the first EGL context exists.

    Triton, which torch imports when its first optimiser is built, carries its own LLVM; once
    Mesa's EGL renderer has loaded the system LLVM, importing triton crashes the process with a
    segmentation fault (reproduced: render a frame, then ``import triton``). Loaded first, both
    coexist. This imports no torch: triton alone, and only where it is installed.
    """
    try:
        import triton  # noqa: F401
    except ImportError:
        pass


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """An offscreen renderer, headless even if MuJoCo was imported before ``MUJOCO_GL=egl`` was
    set: it then picked GLFW, which needs a display, so without one the EGL context is swapped
    in first (after a failed GLFW attempt MuJoCo's GL state cannot be recovered)."""
    from mujoco.rendering.classic import gl_context

    current = getattr(gl_context, "GLContext", None)
    if _headless() and current is not None and "glfw" in getattr(current, "__module__", ""):
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        try:
            from mujoco import egl
        except Exception as exc:
            raise HardwareError("no display and no EGL for offscreen rendering; set MUJOCO_GL="
                                f"egl (or osmesa) before importing mujoco ({exc})") from exc
        gl_context.GLContext = egl.GLContext
    _preload_triton()
    return mujoco.Renderer(model, height, width)


class SimCamera(_SimDevice[CameraWorld], Camera):
    """The D435: MuJoCo's offscreen renderer for colour and planar depth at 640 x 480."""

    def __init__(self, world: CameraWorld, rng: np.random.Generator) -> None:
        super().__init__(world)
        c = world.cfg.camera
        self._rng = rng
        fy = float(c.fy)
        # MuJoCo's pinhole (fovy) has square pixels and the principal point at the image
        # centre; pixel centres sit at integer OpenCV coordinates, hence (W - 1) / 2.
        self._intrinsics = CameraIntrinsics(
            width=int(c.width), height=int(c.height), fx=fy, fy=fy,
            cx=(c.width - 1) / 2.0, cy=(c.height - 1) / 2.0,
        )
        self._renderer: mujoco.Renderer | None = None
        self._renderer_model: mujoco.MjModel | None = None
        # camera.pose_file: the calibrated pose and depth scale reported instead of the truth
        self._calibrated = None if c.pose_file is None else load_camera_pose(c.pose_file)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    @property
    def pose(self) -> np.ndarray:
        """T_base_cam of the OpenCV camera frame (x right, y down, z forward): the calibrated
        one when ``camera.pose_file`` is set, else the true one."""
        if self._calibrated is not None:
            return self._calibrated[0].copy()
        return self.true_pose

    @property
    def true_pose(self) -> np.ndarray:
        """The camera's true T_base_cam in the simulation."""
        w = self._world
        w.sync()
        T = np.eye(4)
        T[:3, :3] = w.data.cam_xmat[w.camera_id].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = w.data.cam_xpos[w.camera_id]
        return T

    def _get_renderer(self) -> mujoco.Renderer:
        w = self._world
        if self._renderer is None or self._renderer_model is not w.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = make_renderer(w.model, self._intrinsics.height,
                                            self._intrinsics.width)
            self._renderer_model = w.model
        return self._renderer

    def read(self) -> RGBDFrame:
        self._require()
        w = self._world
        c = w.cfg.camera
        renderer = self._get_renderer()
        w.sync()
        renderer.disable_depth_rendering()
        renderer.update_scene(w.data, camera=CAMERA_NAME)
        color = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(w.data, camera=CAMERA_NAME)
        depth = renderer.render().astype(np.float32, copy=True)
        renderer.disable_depth_rendering()
        depth[(depth >= c.zfar * 0.999) | (depth < c.depth_min)] = 0.0
        if c.depth_noise_std > 0:
            valid = depth > 0
            noise = self._rng.normal(0.0, c.depth_noise_std, size=depth.shape).astype(np.float32)
            depth[valid] += noise[valid]
        if self._calibrated is not None:
            depth *= np.float32(self._calibrated[1])
        return RGBDFrame(color=color, depth=depth, intrinsics=self._intrinsics,
                         T_base_cam=self.pose, timestamp=float(w.data.time),
                         meta={"source": "mujoco", "camera": CAMERA_NAME})

    def disconnect(self) -> None:
        super().disconnect()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._renderer_model = None
