"""The physics of the simulated cell: ``SimPhysics`` compiles the model of ``model.build_spec``
and steps it with the arm and gripper controllers in the loop.

This is the plant the devices (``devices``), the scene manager (``scene``) and a digital twin
drive: the compiled ``model`` and ``data``, a joint target (eq. 29, computed torque) or a joint
torque for the arm, the RG2 finger servos and their width, the contact force on the gripper, and
the swap to a recompiled model when the scene's objects change. ``world.SimWorld`` adds the
devices and the scene on top. Frames: the MuJoCo world frame *is* the UR controller's ``base``
frame, so every pose the simulator reports is already in the robot frame (see ``model``).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from pushgrasp.hal.interfaces import MotionEvent
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.sim.model import (
    ARM_ACTUATORS,
    ARM_JOINTS,
    CAMERA_NAME,
    FINGER_ACTUATORS,
    FINGER_JOINTS,
    GRIPPER_BODY,
    TOOL0_BODY,
    SimulationFault,
    SpecHook,
    build_spec,
    default_workspace,
)

MotionListener = Callable[[MotionEvent], None]
_BAD_STATE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")


class SimPhysics:
    """The MuJoCo model and data of the cell, stepped with the arm and gripper controllers.

    ``seed`` decides every random choice (``rng``: object drops; ``noise_rng``: depth noise): the
    same config and seed give the same scenes bit for bit. ``spec_hook(spec)`` may add bodies
    before the first compile. The model is recompiled when the scene's objects change
    (``install_model``), so hold on to this object, not to ``model``/``data``.
    """

    def __init__(self, cfg: SimConfig | None = None, seed: int = 0,
                 spec_hook: SpecHook | None = None) -> None:
        self.cfg = cfg if cfg is not None else SimConfig()
        if not isinstance(self.cfg, SimConfig):
            raise TypeError(f"cfg must be a SimConfig, got {type(self.cfg).__name__}")
        self.seed = int(seed)
        seeds = np.random.SeedSequence(self.seed).spawn(2)
        self.rng = np.random.default_rng(seeds[0])  # scene randomness
        self.noise_rng = np.random.default_rng(seeds[1])  # the camera's depth noise
        self.workspace = default_workspace()
        self.base_spec = build_spec(self.cfg, spec_hook)
        self.model: mujoco.MjModel
        self.data: mujoco.MjData
        self.install_model(self.base_spec.copy().compile())
        # called after every physics step when set (the scene watches lifted objects with it)
        self.after_step: Callable[[], None] | None = None
        # called when a device command ends (``MotionEvent``): the phases of a primitive
        self.motion_listeners: list[MotionListener] = []
        self.reset_robot()

    # -- model bookkeeping -----------------------------------------------------------------
    def install_model(self, model: mujoco.MjModel) -> None:
        """Adopt a freshly compiled model of this cell (the base spec plus any bodies, e.g. the
        scene's objects) with new ``data``; the devices follow it. Robot state is *not* carried
        over: call ``reset_robot``."""
        self.model = model
        self.data = mujoco.MjData(model)
        m = model
        self.arm_joint_ids = np.array([m.joint(n).id for n in ARM_JOINTS])
        self.arm_qpos = m.jnt_qposadr[self.arm_joint_ids].copy()
        self.arm_dof = m.jnt_dofadr[self.arm_joint_ids].copy()
        self.arm_act = np.array([m.actuator(n).id for n in ARM_ACTUATORS])
        fj = np.array([m.joint(n).id for n in FINGER_JOINTS])
        self.finger_qpos = m.jnt_qposadr[fj].copy()
        self.finger_dof = m.jnt_dofadr[fj].copy()
        self.finger_act = np.array([m.actuator(n).id for n in FINGER_ACTUATORS])
        self.tool0_id = m.body(TOOL0_BODY).id
        grip = m.body(GRIPPER_BODY).id
        self.gripper_body_ids = np.array([b for b in range(m.nbody)
                                          if _has_ancestor(m, b, grip)], dtype=int)
        self.tcp_site_id = m.site("rg2_tcp").id
        self.camera_id = m.camera(CAMERA_NAME).id
        # the arm's coordinates are the first six of the tree (contiguous): slices are cheaper
        if not (np.array_equal(self.arm_qpos, np.arange(6))
                and np.array_equal(self.arm_dof, np.arange(6))
                and np.array_equal(self.arm_act, np.arange(6))):
            raise RuntimeError("the UR5 joints must be the model's first 6 coordinates; a "
                               "spec_hook must not add joints before the robot")
        self._arm_qslice = slice(0, 6)
        self._arm_slice = slice(0, 6)
        self._computed_torque = self.cfg.arm.controller == "computed_torque"
        self._pd_kp = np.asarray(self.cfg.arm.pd_kp, dtype=float)
        self._pd_kd = np.asarray(self.cfg.arm.pd_kd, dtype=float)
        self._vec = np.zeros(m.nv)
        self._acc = np.zeros(6)
        self._tmp = np.zeros(6)
        self._kp = float(self.cfg.arm.kp)
        self._kd = float(self.cfg.arm.kd)
        fa = self.finger_act
        if not np.array_equal(fa, np.arange(fa[0], fa[0] + len(fa))):
            raise RuntimeError("the RG2 finger servos must be consecutive actuators")
        self._finger_act_slice = slice(int(fa[0]), int(fa[0]) + len(fa))
        self._scratch = mujoco.MjData(m)
        self._Ma = np.zeros(m.nv)
        self._arm_target = (np.zeros(6), np.zeros(6), np.zeros(6))
        self._arm_torque_command: np.ndarray | None = None  # set_arm_torque, until a target
        open_half = float(m.actuator_ctrlrange[self.finger_act[0], 1])
        self._grip_ctrl = [open_half, open_half]  # each finger's commanded half gap
        self._grip_goal = open_half
        self._grip_rate = 0.0
        self._grip_lead = float(self.cfg.gripper.servo_lead)
        self._finger_servos = [(int(q), int(a)) for q, a in zip(self.finger_qpos, self.finger_act,
                                                                strict=True)]
        self._warnings0 = np.array([w.number for w in self.data.warning])
        self.fatal_error: str | None = None
        self._dirty = True

    def reset_robot(self) -> None:
        """Arm at ``arm.home_q`` at rest, fingers fully open, controllers holding that."""
        d = self.data
        home = np.asarray(self.cfg.arm.home_q, dtype=float)
        d.qpos[self.arm_qpos] = home
        d.qvel[self.arm_dof] = 0.0
        half = self.cfg.gripper.max_width / 2
        d.qpos[self.finger_qpos] = half
        d.qvel[self.finger_dof] = 0.0
        self._arm_target = (home.copy(), np.zeros(6), np.zeros(6))
        self._arm_torque_command = None
        self._grip_ctrl = [half, half]
        self._grip_goal = half
        self._grip_rate = 0.0
        d.ctrl[self.finger_act] = half
        d.ctrl[:6] = 0.0
        self.set_gripper_force(self.cfg.gripper.default_force)
        mujoco.mj_forward(self.model, d)
        self._dirty = False

    # -- control -------------------------------------------------------------------------
    def set_arm_target(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        """Track joint position ``q`` (rad), velocity ``qd`` and acceleration ``qdd`` (each (6,))
        from the next step on: eq. 29 as computed torque (``ArmConfig.controller``). The arrays
        are kept, not copied (the arm's trajectory loop hands one sample per step)."""
        self._arm_target = (q, qd, qdd)
        self._arm_torque_command = None

    @property
    def arm_target(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joint target ``(q, qd, qdd)`` the arm controller tracks."""
        return self._arm_target

    def set_arm_torque(self, tau: np.ndarray) -> None:
        """Apply joint torques ``tau`` (N m, (6,)) as they are at every step from the next one
        on, bypassing the position controller (no gravity compensation is added; MuJoCo clips
        them to the actuators' torque limits) until ``set_arm_target`` or ``reset_robot``."""
        tau = np.asarray(tau, dtype=float).reshape(-1)
        if tau.shape != (6,) or not np.all(np.isfinite(tau)):
            raise ValueError(f"arm torque must be 6 finite numbers (N m), got {tau.tolist()}")
        self._arm_torque_command = tau.copy()

    @property
    def finger_width(self) -> float:
        """The RG2's opening (m): the sum of the two fingers' half gaps, clipped to
        ``[0, gripper.max_width]`` (the end stops are soft: at 40 N the closed fingers overlap
        by < 1 mm, reported as 0)."""
        width = self.data.qpos[self.finger_qpos].sum()
        return float(np.clip(width, 0.0, self.cfg.gripper.max_width))

    def set_gripper_goal(self, half_gap: float, rate: float) -> None:
        """Ramp each finger's commanded half gap toward ``half_gap`` at ``rate`` m/s."""
        lo, hi = self.model.actuator_ctrlrange[self.finger_act[0]]
        self._grip_goal = float(np.clip(half_gap, lo, hi))
        self._grip_rate = float(rate)
        # restart the ramp from where the fingers are (never jump the servo target)
        self._grip_ctrl = [float(np.clip(q, lo, hi)) for q in self.data.qpos[self.finger_qpos]]
        self.data.ctrl[self._finger_act_slice] = self._grip_ctrl

    def gripper_ramp_done(self) -> bool:
        """Whether both fingers' commanded half gaps have reached the goal of the ramp."""
        return self._grip_ctrl[0] == self._grip_ctrl[1] == self._grip_goal

    def set_gripper_force(self, force: float) -> None:
        """Limit each finger servo's force to ``force`` (N)."""
        self.model.actuator_forcerange[self.finger_act] = [-float(force), float(force)]

    def _arm_torque(self) -> np.ndarray:
        """Eq. 29 as computed torque: M(q) (qdd_d + Kp e + Kd de) + C qd + G - passive.

        Written with in-place numpy on preallocated buffers: it runs at every physics step."""
        m, d = self.model, self.data
        q_d, qd_d, qdd_d = self._arm_target
        a = self._acc
        if self._computed_torque:
            np.subtract(q_d, d.qpos[:6], out=a)
            a *= self._kp
            np.subtract(qd_d, d.qvel[:6], out=self._tmp)
            self._tmp *= self._kd
            a += self._tmp
            a += qdd_d
            self._vec[:6] = a
            mujoco.mj_mulM(m, d, self._Ma, self._vec)
            tau = self._Ma[:6] + d.qfrc_bias[:6]
        else:
            tau = self._pd_kp * (q_d - d.qpos[:6]) + self._pd_kd * (qd_d - d.qvel[:6]) \
                + d.qfrc_bias[:6]
        tau -= d.qfrc_passive[:6]
        return tau

    def step_once(self) -> None:
        """One physics step with the arm and gripper controllers in the loop.

        A MuJoCo fatal error (e.g. a degenerate contact frame) becomes a ``SimulationFault``
        and stays reported by ``scene.check_fault()`` until the scene is rebuilt."""
        try:
            self._step_once()
        except mujoco.FatalError as exc:
            self.fatal_error = f"MuJoCo error: {exc}"
            raise SimulationFault(f"simulation fault: {self.fatal_error}; call "
                                  "world.scene.recover()") from exc

    def _step_once(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        torque = self._arm_torque_command
        d.ctrl[:6] = self._arm_torque() if torque is None else torque
        goal, ctrl, lead = self._grip_goal, self._grip_ctrl, self._grip_lead
        if ctrl[0] != goal or ctrl[1] != goal:
            delta = self._grip_rate * m.opt.timestep
            for i, (adr, act) in enumerate(self._finger_servos):
                c = ctrl[i]
                if abs(goal - c) <= delta:
                    c = goal
                elif goal > c:
                    c += delta
                else:
                    c -= delta
                if lead > 0.0:  # never more than `lead` ahead of the finger (GripperConfig)
                    q = d.qpos[adr]
                    c = min(max(c, q - lead), q + lead)
                ctrl[i] = c
                d.ctrl[act] = c
        mujoco.mj_step2(m, d)
        self._dirty = True
        if self.after_step is not None:
            self.after_step()

    def step(self, n: int) -> None:
        """``n`` physics steps, the arm holding its target."""
        for _ in range(int(n)):
            self.step_once()

    def gripper_contact_force(self) -> float:
        """Magnitude (N) of the net contact force on the RG2 (housing and fingers) at the last
        step: what a guarded move reads (the real arm estimates it at the tool flange)."""
        m, d = self.model, self.data
        mujoco.mj_rnePostConstraint(m, d)
        return float(np.linalg.norm(d.cfrc_ext[self.gripper_body_ids, 3:].sum(axis=0)))

    def tcp_points(self, q: np.ndarray) -> np.ndarray:
        """Fingertip-centre positions (N, 3) in base for arm joint vectors ``q`` (N, 6), from the
        simulator's own kinematics (fingers as they are now)."""
        m, sd = self.model, self._scratch
        sd.qpos[:] = self.data.qpos
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            sd.qpos[:6] = qi
            mujoco.mj_kinematics(m, sd)
            out[i] = sd.site_xpos[self.tcp_site_id]
        return out

    def sync(self) -> None:
        """Recompute positions after stepping (MuJoCo's derived quantities lag one step)."""
        if self._dirty:
            mujoco.mj_forward(self.model, self.data)
            self._dirty = False

    def state_edited(self) -> None:
        """Say that ``data.qpos``/``qvel`` were written by hand: the next ``sync`` (every device
        read calls it) recomputes the positions."""
        self._dirty = True

    # -- faults --------------------------------------------------------------------------
    def new_warnings(self) -> list[str]:
        """Simulator warnings raised since the model was installed (MuJoCo resets a diverged
        state by itself and only counts a warning; this makes that visible)."""
        counts = np.array([w.number for w in self.data.warning])
        names = list(mujoco.mjtWarning.__members__)[: len(counts)]
        return [f"{names[i]} x{int(counts[i] - self._warnings0[i])}"
                for i in np.nonzero(counts > self._warnings0)[0]]

    def state_fault(self) -> str | None:
        """A MuJoCo fatal error, a non-finite state or a diverged state MuJoCo reset; else None."""
        if self.fatal_error is not None:
            return self.fatal_error
        d = self.data
        for field in ("qpos", "qvel", "qacc", "ctrl"):
            values = getattr(d, field)
            if not np.all(np.isfinite(values)):
                index = int(np.argmin(np.isfinite(values)))
                return f"non-finite (NaN/Inf) {field} at index {index}"
        bad = [x for x in self.new_warnings() if x.split(" ")[0] in _BAD_STATE_WARNINGS]
        if bad:
            return "MuJoCo reset a diverged state (" + ", ".join(bad) + ")"
        return None

    def motion_fault(self) -> str | None:
        """An exploding arm velocity or a contact penetrating deeper than
        ``scene.fault_penetration``; else None."""
        d = self.data
        arm_speed = float(np.abs(d.qvel[self.arm_dof]).max())
        if arm_speed > 20.0:
            return f"exploding velocity: arm joint at {arm_speed:.1f} rad/s"
        if d.ncon:
            dist = d.contact.dist[: d.ncon]
            k = int(np.argmin(dist))
            if dist[k] < -self.cfg.scene.fault_penetration:
                g1, g2 = d.contact.geom1[k], d.contact.geom2[k]
                n1 = self.model.geom(g1).name or f"geom {g1}"
                n2 = self.model.geom(g2).name or f"geom {g2}"
                return f"deep penetration: {n1} and {n2} overlap by {-dist[k] * 1000:.1f} mm"
        return None

    def check_fault(self) -> str | None:
        """A description of a simulation fault, or None (``SimWorld`` adds its scene's
        objects: ``Scene.check_fault``)."""
        return self.state_fault() or self.motion_fault()

    def raise_on_fault(self) -> None:
        """Raise ``SimulationFault`` if ``check_fault`` reports one."""
        fault = self.check_fault()
        if fault is not None:
            raise SimulationFault(f"simulation fault: {fault}; call world.scene.recover()")

    # -- events --------------------------------------------------------------------------
    def notify_motion(self, event: MotionEvent) -> None:
        """Tell every ``motion_listeners`` entry that a device command ended."""
        for listener in self.motion_listeners:
            listener(event)


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """True if ``ancestor`` is ``body`` or lies on its path to the world body."""
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return ancestor == 0
