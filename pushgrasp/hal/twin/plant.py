"""The MuJoCo workcell as the fake controller's plant: the digital twin's arm, force and RG2.

:class:`MujocoPlant` follows the controller's commanded joint samples with the simulation's own
arm controller (``SimWorld``: computed torque on MuJoCo's inverse dynamics, eq. 29), stepping the
physics ``1/rate / timestep`` times per controller tick (one step at 500 Hz, four at 125 Hz with
the default 2 ms step). A tick's sample is where the arm should be at the tick's end: each step
tracks the command of the time it starts at (the last sample, interpolated linearly toward this
one), with the tick's velocity and acceleration as feed-forward, as ``SimArm.execute`` steps its
trajectory (a target one tick ahead would make the arm lead its command by a tick of travel).
What it reports is MuJoCo's: ``q``/``qd`` are ``qpos``/``qvel`` of the arm, the tool pose is
``tool0``'s body pose (MuJoCo's world frame is the UR base frame), the contact force is the net
contact force on the RG2 (housing and fingers, ``cfrc_ext``) in base, read once per tick.

:class:`MujocoRG2` drives the simulated fingers as the RG2 drives its own: a command ramps the
finger servos at ``gripper.closing_speed`` toward the width, closing past zero so the servos
press with the set force on whatever is between the pads (``default_force``, VPG's 40 N, or
``rg_grip``'s force); the width is the fingers' gap, reported by the controller as the tool
analog voltage. A MuJoCo fatal error stops the physics (nothing steps) and stays reported by
``world.scene.check_fault()`` until the scene is rebuilt.

Callers hold the controller's lock (``FakeURController.lock``) around anything that reads or
changes the world between ticks: the scene, a render.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from pushgrasp.hal.fake.plant import volts_for_width
from pushgrasp.hal.real.config import GripperConfig
from pushgrasp.hal.sim.model import SimulationFault

if TYPE_CHECKING:
    from pushgrasp.hal.sim.world import SimWorld

log = logging.getLogger(__name__)

#: Finger speed (m/s) under which the fingers count as stopped (closed on an object or done).
FINGERS_STILL = 0.002


class MujocoRG2:
    """The RG2 of a ``SimWorld`` seen as a plant gripper (see module docstring)."""

    def __init__(self, world: SimWorld, volts_closed: float = GripperConfig.volts_closed,
                 volts_open: float = GripperConfig.volts_open) -> None:
        self._world = world
        self.max_width = float(world.cfg.gripper.max_width)
        self.target = self.max_width
        self.force = float(world.cfg.gripper.default_force)
        self.volts_closed, self.volts_open = float(volts_closed), float(volts_open)
        self.commands: list[tuple[str, float]] = []

    def command(self, width: float, force: float | None = None) -> None:
        """Move toward ``width`` m; ``force`` (N, clipped to the gripper's range) if given."""
        w = self._world
        g = w.cfg.gripper
        self.target = float(np.clip(width, 0.0, self.max_width))
        if force is not None:
            self.force = float(np.clip(force, g.min_force, g.max_force))
        self.commands.append(("width", self.target))
        w.set_gripper_force(self.force)
        # closing aims past closed, so the servos saturate at the force on an object
        half = self.target / 2 if self.target > 1e-4 else -0.01
        w.set_gripper_goal(half, g.closing_speed / 2)

    def reopen_after_rebuild(self) -> None:
        """A rebuilt scene starts with the fingers fully open: so does the command."""
        self.target = self.max_width

    @property
    def width(self) -> float:
        return self._world.finger_width

    @property
    def moving(self) -> bool:
        w = self._world
        speed = float(np.abs(w.data.qvel[w.finger_dof]).max())
        if speed >= FINGERS_STILL:
            return True
        saturated = bool(np.all(np.abs(w.data.actuator_force[w.finger_act]) >= 0.9 * self.force))
        return not (w.gripper_ramp_done() or saturated)

    @property
    def volts(self) -> float:
        return volts_for_width(self.width, self.max_width, self.volts_closed, self.volts_open)


class MujocoPlant:
    """The MuJoCo workcell followed by the fake controller (see module docstring)."""

    def __init__(self, world: SimWorld, rate: float,
                 volts_closed: float = GripperConfig.volts_closed,
                 volts_open: float = GripperConfig.volts_open) -> None:
        self.world = world
        timestep = float(world.model.opt.timestep)
        steps = (1.0 / float(rate)) / timestep
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(f"the controller period 1/{rate:g} Hz is not a whole number of "
                             f"physics steps of {timestep:g} s; choose rate 500 or 125 Hz with "
                             "robot.sim.physics.timestep 0.002")
        self.substeps = int(round(steps))
        self.rg2 = MujocoRG2(world, volts_closed, volts_open)
        self._q_prev = world.data.qpos[:6].copy()
        self._force = np.zeros(3)
        self._scratch: tuple[mujoco.MjModel, mujoco.MjData] | None = None

    @property
    def q(self) -> np.ndarray:
        return self.world.data.qpos[self.world.arm_qpos].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.world.data.qvel[self.world.arm_dof].copy()

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q``, the controllers holding it."""
        w = self.world
        d = w.data
        d.qpos[w.arm_qpos] = q
        d.qvel[w.arm_dof] = 0.0
        w.set_arm_target(np.array(q, dtype=float), np.zeros(6), np.zeros(6))
        mujoco.mj_forward(w.model, d)
        self.adopt()

    def adopt(self) -> None:
        """Take the world as it is now as the plant's state (after a scene rebuild)."""
        self._q_prev = self.q
        self._force = np.zeros(3)

    def step(self, dt: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        w = self.world
        if w.fatal_error is not None:
            return  # a fatal error stops the physics until the scene is rebuilt
        q = np.array(q, dtype=float)  # the world keeps the target arrays it is given
        qd, qdd = np.array(qd, dtype=float), np.array(qdd, dtype=float)
        n = self.substeps
        try:
            for i in range(n):  # each step tracks the command of the time it starts at
                w.set_arm_target(self._q_prev + (q - self._q_prev) * (i / n), qd, qdd)
                w.step_once()
        except SimulationFault as exc:
            log.warning("twin: %s", exc)
        self._q_prev = q.copy()
        self._force = self._contact_force()

    def _contact_force(self) -> np.ndarray:
        w = self.world
        m, d = w.model, w.data
        if d.ncon == 0:
            return np.zeros(3)
        mujoco.mj_rnePostConstraint(m, d)
        return d.cfrc_ext[w.gripper_body_ids, 3:].sum(axis=0).copy()

    def tcp_pose(self) -> np.ndarray:
        """tool0 in base at the arm's current ``qpos`` (MuJoCo's kinematics)."""
        w = self.world
        if self._scratch is None or self._scratch[0] is not w.model:
            self._scratch = (w.model, mujoco.MjData(w.model))
        sd = self._scratch[1]
        sd.qpos[:] = w.data.qpos
        mujoco.mj_kinematics(w.model, sd)
        T = np.eye(4)
        T[:3, :3] = sd.xmat[w.tool0_id].reshape(3, 3)
        T[:3, 3] = sd.xpos[w.tool0_id]
        return T

    def tcp_force(self) -> np.ndarray:
        return self._force.copy()
