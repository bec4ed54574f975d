"""The one seam between learning and hardware: ``observe()`` heightmaps, ``execute(action)``.

The learner thinks in heightmap pixels and rotation indices; the workcell turns an
:class:`Action` into a base-frame target and calls the motion primitives of ``control``:

* the heightmaps cover the workcell's ``view``: the workspace, grown by ``view_margin_pixels``
  (default 0) on every side, so that an object lying across the border is seen whole; control
  refuses targets outside the workspace itself, and the agent masks the margin
  (``Agent.set_view``).
* ``x, y`` = centre of the pixel (``Workspace.pixel_to_xy`` of the view); ``theta = rotation *
  2 pi / k``, the gripper's closing direction for a grasp and the push direction for a push,
  with ``k`` the rotation count of the networks that chose the action (``model.num_rotations``,
  which the :class:`Action` carries; the paper's 36 by default).
  Direction ``(cos theta, sin theta)`` in the base frame is ``(d col, d row)`` on the heightmap,
  since columns follow x and rows follow y.
* grasp ``z`` = table + the surface height at the pixel; the primitive descends its grasp depth
  (paper: 3 cm) below it.
* push ``z`` = table + the highest point in a window of the fingers' footprint around the pixel
  (VPG: finger width 2 cm, so 11 x 11 pixels) + ``push_height_margin``: the closed fingers touch
  down beside, never onto, an object.

The workcell is built from ``hal`` devices only, so the same class drives the simulation and the
real UR5 (``robot=real`` is a config change). For the simulation it also holds the scene, which
gives the true object count, detects objects pushed out of the workspace and simulator faults,
removes lifted objects, and re-drops training blocks or reloads a test case on ``reset()``.

Where the contract was silent: a target that control refuses (unreachable, out of the workspace)
gives ``executed=False`` with nothing moved; a simulator fault or a hardware error during a
simulated action is recovered by a scene reset and reported in ``Outcome.fault`` (and
``needs_reset()`` answers ``"fault"`` until ``reset()``); on the real robot a hardware error is
raised, because only the operator can clear a protective stop. A hardware error while observing
(a camera stream that stopped) is handled in ``observe()`` for every loop: see
:meth:`Workcell.observe`. On the real robot the workspace
counts as empty when fewer than ``empty_pixels`` (300) heightmap pixels are above
``empty_height`` (2 cm), as in VPG; in the simulation the scene's object count decides. A grasped
object is released after the primitive returned home (outside the workspace: put a bin under the
home pose of the real robot); in the simulation it is removed from the scene first. The scene
watches every grasp (``scene.watch_lifts``): an object the grasp lifted ``scene.lifted_height``
above the table is removed, as VPG and the paper count it picked, wherever it lands: still in
the hand, or slipped out on the way home onto the table outside the workspace; one that fell
back inside the workspace stays. ``needs_reset()`` answers ``"object out of workspace"`` only
for an object a push or a collision moved out (training resets then; the evaluation goes on,
see ``learning.metrics``); ``objects_pushed_out()`` counts them.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from pushgrasp.hal.interfaces import (
    Arm,
    Camera,
    Gripper,
    HardwareError,
    OutOfWorkspace,
    Scene,
    SceneSampler,
)
from pushgrasp.workspace import Workspace

if TYPE_CHECKING:  # imported for types only; the real modules load lazily (see _default_*)
    from pushgrasp.perception.heightmap import Heightmaps

N_ROTATIONS = 36  # the paper's k (``model.num_rotations`` defaults to it)
PRIMITIVES = ("push", "grasp")

RESET_EMPTY = "empty workspace"
RESET_OUT = "object out of workspace"
RESET_FAULT = "fault"

#: times ``observe()`` restarts a camera that gave no frame before it gives up (or, on the real
#: robot, asks the operator)
CAMERA_RESTARTS = 3

log = logging.getLogger(__name__)


def rotation_theta(rotation: int, num_rotations: int = N_ROTATIONS) -> float:
    """The angle (rad) of rotation index ``rotation`` of ``num_rotations``:
    ``rotation * 2 pi / num_rotations``."""
    return rotation * 2.0 * math.pi / num_rotations


@dataclass
class Action:
    """What the agent chose: a primitive at a heightmap pixel and one of ``num_rotations``
    rotations (the networks' ``model.num_rotations``)."""

    primitive: str  # "push" | "grasp"
    rotation: int  # 0..num_rotations - 1, angle = rotation * 2*pi/num_rotations
    row: int
    col: int  # heightmap pixel
    q_value: float
    num_rotations: int = N_ROTATIONS

    @property
    def theta(self) -> float:
        return rotation_theta(self.rotation, self.num_rotations)


@dataclass
class Outcome:
    """What happened when an action was executed."""

    action: Action
    position: tuple[float, float, float]  # base-frame target (x, y, z)
    theta: float
    executed: bool  # False if the target was refused (unreachable, out of workspace)
    grasp_success: bool
    seconds: float  # wall time spent executing (sim or robot)
    fault: str | None  # a recovered simulator fault or hardware problem, else None
    removed: int = 0  # objects the grasp took out of the scene (simulation; see module doc)
    grasp_opening: float | None = None  # m, the fitted jaw opening (primitives.grasp_opening=fit)
    # the cell could not be observed after the action (``Workcell.observe``): the next
    # heightmaps show the cell after recovery, not what the action left
    unobserved: bool = False


# called by ``Workcell.execute`` with (action, None) as it starts and (action, outcome) at its end
ActionListener = Callable[[Action, Outcome | None], None]


@dataclass
class WorkcellConfig:
    """How pixels become targets and when the cell needs a reset (``workcell:`` in the configs)."""

    push_finger_width: float = 0.02  # m; footprint window for the push height (VPG)
    push_height_margin: float = 0.0  # m added to the highest point under the footprint
    empty_height: float = 0.02  # m; a pixel above this holds an object (real robot)
    empty_pixels: int = 300  # fewer such pixels: the workspace is empty (real robot)
    # the heightmap covers the workspace and this many pixels past each of its sides (its
    # ``view``), so an object lying across the border is seen whole; actions stay inside the
    # workspace. 0: the heightmap is the workspace (the paper, VPG)
    view_margin_pixels: int = 0

    def __post_init__(self) -> None:
        v = self.view_margin_pixels
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 64:
            raise ValueError(f"workcell.view_margin_pixels must be a whole number of heightmap "
                             f"pixels in [0, 64] (how far the heightmap reaches past the "
                             f"workspace; 0: not at all), got {v!r}")
        if self.push_finger_width < 0:
            raise ValueError(f"workcell.push_finger_width must be >= 0 m, got "
                             f"{self.push_finger_width}")
        if self.empty_pixels < 0:
            raise ValueError(f"workcell.empty_pixels must be >= 0, got {self.empty_pixels}")


def _default_heightmaps(frame, workspace):
    from pushgrasp.perception.heightmap import heightmaps

    return heightmaps(frame, workspace)


def _default_push(*args, **kwargs):
    from pushgrasp.control.primitives import push

    return push(*args, **kwargs)


def _default_grasp(*args, **kwargs):
    from pushgrasp.control.primitives import grasp

    return grasp(*args, **kwargs)


def _refusal_types() -> tuple[type[BaseException], ...]:
    """Errors meaning 'target refused, nothing moved'."""
    types: list[type[BaseException]] = [OutOfWorkspace]
    try:
        from pushgrasp.kinematics.ik import UnreachableError

        types.append(UnreachableError)
    except ImportError:  # kinematics not installed in a stripped-down test environment
        pass
    return tuple(types)


def view_geometry(cell: Any, default_size: int = 224) -> tuple[int, int]:
    """``(side, margin)`` of the square heightmaps a workcell observes: the side of its ``view``
    in pixels and its ``view_margin_pixels``; ``(default_size, 0)`` for a stand-in without a
    workspace (a test double)."""
    view = getattr(cell, "view", None) or getattr(cell, "workspace", None)
    if view is None:
        return int(default_size), 0
    margin = getattr(getattr(cell, "cfg", None), "view_margin_pixels", 0)
    return int(view.shape[0]), int(margin)


@dataclass(frozen=True)
class GraspLanding:
    """The landing check of ``primitives.grasp_landing`` (``clear``, ``enclosing`` or
    ``centred``) for one gripper and workspace: ``rule(height, num_rotations)`` is ``(rotation,
    row, col) -> bool`` on that heightmap, rotation ``r`` of ``num_rotations`` (the networks'
    count) at ``r * 2 pi / num_rotations``. Plain data, so it pickles (the Ape-X learner takes
    its actors' rule)."""

    mode: str
    primitive: Any  # control.motion.PrimitiveConfig
    max_width: float  # m, the gripper's full opening
    workspace: Workspace

    def __call__(self, height: np.ndarray, num_rotations: int = N_ROTATIONS
                 ) -> Callable[[int, int, int], bool]:
        from pushgrasp.control.config import grasp_full_opening, grasp_tip_height
        from pushgrasp.perception.grasp_opening import (
            along_thin_wall,
            clear_opening,
            encloses_something,
            surrounded,
        )

        cfg, h, ws = self.primitive, np.asarray(height), self.workspace
        full = grasp_full_opening(cfg, self.max_width)
        enclosing, both_sides = self.mode in ("enclosing", "centred"), self.mode == "centred"
        straddle, wall = cfg.grasp_straddle, cfg.grasp_wall_thickness

        def check(rotation: int, row: int, col: int) -> bool:
            theta = rotation_theta(rotation, num_rotations)
            tip = grasp_tip_height(cfg, float(h[row, col]))
            opening = clear_opening(h, row, col, theta, tip, ws, full, 0.0,
                                    cfg.finger_thickness, cfg.finger_width, straddle=straddle,
                                    finger_length=cfg.finger_length)
            if opening is None:
                return False
            if enclosing and not (encloses_something(h, row, col, theta, tip, ws,
                                                     cfg.finger_width, both_sides=both_sides)
                                  or straddle and surrounded(h, row, col, theta, tip, ws,
                                                             0.5 * opening)):
                return False
            return wall is None or not along_thin_wall(h, row, col, theta, tip, ws, wall)

        return check


class Workcell:
    """Observe heightmaps and execute push/grasp actions on a robot, simulated or real.

    ``scene`` is the simulation's scene manager (``hal.sim``), or None on the real robot.
    ``sampler`` (``hal.sim.samplers``: a random or border drop, packed grids, a test case) is how
    ``reset()`` arranges the scene, resized to ``n_objects`` objects (the paper trains with 10);
    None: ``n_objects`` random training blocks dropped.
    """

    def __init__(self, arm: Arm, gripper: Gripper, camera: Camera, workspace: Workspace,
                 primitive_cfg: Any, cfg: WorkcellConfig | None = None, scene: Scene | None = None,
                 sampler: SceneSampler | None = None, n_objects: int = 10, seed: int = 0,
                 heightmap_fn: Callable | None = None, push_fn: Callable | None = None,
                 grasp_fn: Callable | None = None,
                 manual_reset: Callable[[str], Any] | None = None) -> None:
        self.arm, self.gripper, self.camera = arm, gripper, camera
        self.workspace = workspace
        self.primitive_cfg = primitive_cfg
        self.cfg = cfg or WorkcellConfig()
        # what the heightmaps cover: the workspace and the view margin around it
        self.view = workspace.grown(self.cfg.view_margin_pixels)
        self.scene = scene
        self.sampler = sampler
        if n_objects < 1:
            raise ValueError(f"a workcell drops at least 1 object on reset, got n_objects="
                             f"{n_objects}")
        self.n_objects = int(n_objects)
        self.rng = np.random.default_rng(seed)
        self._heightmap_fn = heightmap_fn or _default_heightmaps
        self._push_fn = push_fn or _default_push
        self._grasp_fn = grasp_fn or _default_grasp
        self._manual_reset = manual_reset  # real robot: ask the operator (e.g. ``input``)
        self._refused = _refusal_types()
        self._last: Heightmaps | None = None
        self._fault: str | None = None
        self._pending: Outcome | None = None  # the last action's outcome, until observed after
        self.action_listeners: list[ActionListener] = []

    @property
    def testcase(self) -> list[Any] | None:
        """The objects every reset places (a test-case sampler), or None where they are drawn."""
        objects = self.sampler.objects if self.sampler is not None else None
        return list(objects) if objects is not None else None

    @testcase.setter
    def testcase(self, objects: Sequence[Any]) -> None:
        """Place exactly ``objects`` at every reset from now on (e.g. a case moved between
        runs)."""
        if self.sampler is None:
            raise ValueError("this workcell has no scene sampler to place a test case with; "
                             "build it with sampler=hal.sim.samplers.TestCase(objects)")
        self.sampler = self.sampler.placing(objects)

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_world(cls, world: Any, primitive_cfg: Any, cfg: WorkcellConfig | None = None,
                   **kwargs: Any) -> Workcell:
        """A workcell over a ``hal.sim.SimWorld`` (or any object with ``.arm .gripper .camera
        .workspace`` and optionally ``.scene``)."""
        return cls(world.arm, world.gripper, world.camera, world.workspace, primitive_cfg, cfg,
                   scene=getattr(world, "scene", None), **kwargs)

    def connect(self) -> None:
        for dev in (self.arm, self.gripper, self.camera):
            dev.connect()

    def disconnect(self) -> None:
        for dev in (self.camera, self.gripper, self.arm):
            dev.disconnect()

    def __enter__(self) -> Workcell:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()

    # -- the contract ------------------------------------------------------------------------

    def observe(self) -> Heightmaps:
        """Capture one RGB-D frame and project it into colour and height heightmaps.

        A ``HardwareError`` while reading the frame (a stream that stopped: ``HardwareTimeout``)
        is handled here, once for every loop: the action executed last is recorded as faulted
        with the error as its reason (its outcome's ``fault``, unless it already had one, and
        ``unobserved``; ``needs_reset()`` answers ``"fault"``), the cell recovers as after a
        faulted action (simulation and twin: ``scene.recover()``, where the twin first brings
        the robot back and leaves the arm stopped) and the camera is restarted, up to
        ``CAMERA_RESTARTS`` times. The heightmaps returned then show the recovered cell. On the
        real robot, when the restarts do not help, the operator is asked (``manual_reset``) and
        the camera restarted again; without an operator the error is raised. An error right
        after a reset (no action to fault) only restarts the camera."""
        try:
            frame = self.camera.read()
        except HardwareError as exc:
            frame = self._recover_camera(exc)
        self._last = self._heightmap_fn(frame, self.view)
        self._pending = None
        return self._last

    def _recover_camera(self, error: HardwareError) -> Any:
        """Record the camera's ``error`` on the pending action, recover the cell and restart
        the camera; returns the first frame read after the restart (see :meth:`observe`)."""
        reason = f"{type(error).__name__}: {error}"
        pending, self._pending = self._pending, None
        log.warning("workcell: observing failed (%s); restarting the camera", reason)
        if pending is not None:
            pending.unobserved = True
            if pending.fault is None:
                pending.fault = reason
            self._fault = self._fault or pending.fault
            if self.scene is not None:
                self.scene.recover()
        while True:
            for _ in range(CAMERA_RESTARTS):
                self.camera.disconnect()
                try:
                    self.camera.connect()
                    return self.camera.read()
                except HardwareError as exc:
                    error = exc
            if self.scene is not None or self._manual_reset is None:
                raise error
            self._manual_reset(f"[workcell] the camera gives no frame ({type(error).__name__}: "
                               f"{error}); check it and its USB cable, then press Enter ")

    def target(self, action: Action, heightmaps: Heightmaps) -> tuple[float, float, float, float]:
        """Base-frame ``(x, y, z, theta)`` for ``action`` on ``heightmaps`` (see module doc)."""
        self._check(action, heightmaps)
        x, y = self.view.pixel_to_xy(action.row, action.col)
        height = np.asarray(heightmaps.height)
        if action.primitive == "grasp":
            h = float(height[action.row, action.col])
        else:
            k = int(round(0.5 * self.cfg.push_finger_width / self.workspace.resolution))
            window = height[max(action.row - k, 0): action.row + k + 1,
                            max(action.col - k, 0): action.col + k + 1]
            h = float(np.max(window)) + self.cfg.push_height_margin
        z = self.workspace.z_table + max(h, 0.0)
        return x, y, z, action.theta

    def execute(self, action: Action, heightmaps: Heightmaps) -> Outcome:
        """Run the action's primitive at its target and report what happened. Each entry of
        ``action_listeners`` is called with ``(action, None)`` first and with ``(action,
        outcome)`` once it is over (what a measurement of the action's phases hooks into)."""
        for listener in self.action_listeners:
            listener(action, None)
        x, y, z, theta = self.target(action, heightmaps)
        t0 = time.perf_counter()
        executed, success, fault = True, False, None
        opening: float | None = None
        if self.scene is not None and action.primitive == "grasp":
            self.scene.watch_lifts()
        try:
            if action.primitive == "grasp":
                pcfg = self._grasp_cfg(action, heightmaps, z)
                if pcfg is not self.primitive_cfg:
                    opening = float(pcfg.grasp_width)
                success = bool(self._grasp_fn(self.arm, self.gripper, x, y, z, theta,
                                              self.workspace, pcfg))
            else:
                self._push_fn(self.arm, self.gripper, x, y, z, theta, self.workspace,
                              self.primitive_cfg)
        except self._refused:
            executed = False
        except HardwareError as exc:
            if self.scene is None:  # real robot: the operator must act (protective stop, ...)
                raise
            fault = f"{type(exc).__name__}: {exc}"
        removed = 0
        if self.scene is not None:
            fault, removed = self._after_sim_action(self.scene, action, success, fault)
        elif success:  # real robot: the primitive ends at home, outside the workspace: drop it
            self.gripper.open()
        self._fault = fault or self._fault
        outcome = Outcome(action, (x, y, z), theta, executed, success and fault is None,
                          time.perf_counter() - t0, fault, removed, opening)
        self._pending = outcome
        for listener in self.action_listeners:
            listener(action, outcome)
        return outcome

    def objects_left(self) -> int | None:
        """Objects in the workspace (simulation); None on the real robot."""
        if self.scene is None:
            return None
        return int(self.scene.count_in_workspace())

    def objects_pushed_out(self) -> int | None:
        """Objects of the scene that left the workspace other than in the hand: pushed, knocked
        or thrown out (simulation; None on the real robot)."""
        return len(self.scene.objects_out()) if self.scene is not None else None

    def needs_reset(self) -> str | None:
        """Why the cell must be reset: ``"fault"``, ``"object out of workspace"``,
        ``"empty workspace"``; None if it can go on."""
        if self._fault is not None:
            return RESET_FAULT
        if self.scene is not None:
            if self.scene.objects_out():  # objects off the workspace or the table
                return RESET_OUT
            return RESET_EMPTY if self.scene.count_in_workspace() == 0 else None
        if self._last is None:
            return None
        m = self.cfg.view_margin_pixels  # objects in the view margin lie outside the workspace
        h = np.asarray(self._last.height)
        inside = h[m:h.shape[0] - m, m:h.shape[1] - m]
        occupied = int(np.count_nonzero(inside > self.cfg.empty_height))
        return RESET_EMPTY if occupied < self.cfg.empty_pixels else None

    def reset(self, n_objects: int | None = None) -> None:
        """Simulation: a new scene from the sampler for ``n_objects`` (default
        ``self.n_objects``; a test case places its own objects). Real robot: open the gripper
        and wait for the operator to re-spread the objects (``manual_reset(message)``, e.g.
        ``input``; None: do not wait)."""
        self._fault = None
        self._last = None
        self._pending = None
        if self.scene is None:
            self.gripper.open()
            if self._manual_reset is not None:
                self._manual_reset(f"[workcell] spread {int(n_objects or self.n_objects)} objects "
                                   f"in the workspace, then press Enter ")
            return
        n = int(n_objects or self.n_objects)
        self.scene.reset(n if self.sampler is None else self.sampler.resized(n), rng=self.rng)

    # -- internals ---------------------------------------------------------------------------

    def _check(self, action: Action, heightmaps: Heightmaps) -> None:
        if action.primitive not in PRIMITIVES:
            raise ValueError(f"action.primitive must be 'push' or 'grasp', got "
                             f"{action.primitive!r}")
        k = int(action.num_rotations)
        if k < 1:
            raise ValueError(f"action.num_rotations must be >= 1 (the networks' "
                             f"model.num_rotations), got {action.num_rotations}")
        if not 0 <= int(action.rotation) < k:
            raise ValueError(f"action.rotation must be in 0..{k - 1} (one of "
                             f"model.num_rotations={k}), got {action.rotation}")
        rows, cols = np.asarray(heightmaps.height).shape
        if not (0 <= action.row < rows and 0 <= action.col < cols):
            raise ValueError(f"action pixel (row={action.row}, col={action.col}) lies outside "
                             f"the {rows} x {cols} heightmap")

    def _primitive_option(self, name: str, default: str) -> Any:
        """``primitives.<name>`` of a config, a mapping, or anything else (``default``)."""
        given = self.primitive_cfg
        if isinstance(given, Mapping):
            return given.get(name, default)
        return getattr(given, name, default)

    def _grasp_cfg(self, action: Action, heightmaps: Heightmaps, z: float) -> Any:
        """The primitive config for this grasp: as given, or with ``grasp_width`` fitted to
        the heightmap where ``primitives.grasp_opening`` is ``"fit"``."""
        given = self.primitive_cfg
        if self._primitive_option("grasp_opening", "full") != "fit":
            return given
        from pushgrasp.control.config import grasp_full_opening, grasp_tip_height
        from pushgrasp.control.motion import as_config
        from pushgrasp.perception.grasp_opening import fit_grasp_opening

        cfg = as_config(given)
        width = fit_grasp_opening(np.asarray(heightmaps.height), action.row, action.col,
                                  action.theta, grasp_tip_height(cfg, z - self.workspace.z_table),
                                  self.view, grasp_full_opening(cfg, self.gripper.max_width),
                                  cfg.grasp_clearance, cfg.finger_thickness, cfg.finger_width,
                                  straddle=cfg.grasp_straddle, finger_length=cfg.finger_length)
        return replace(cfg, grasp_width=width)

    def landing_rule(self) -> GraspLanding | None:
        """``primitives.grasp_landing`` as a picklable rule on heightmaps (a learner in another
        process rebuilds the same check from it); None with ``any``."""
        from pushgrasp.control.config import GRASP_LANDINGS
        from pushgrasp.control.motion import as_config

        mode = self._primitive_option("grasp_landing", "any")
        if mode == "any" or mode not in GRASP_LANDINGS:
            return None

        return GraspLanding(mode, as_config(self.primitive_cfg), float(self.gripper.max_width),
                            self.view)

    def landing_check(self, height: np.ndarray, num_rotations: int = N_ROTATIONS
                      ) -> Callable[[int, int, int], bool] | None:
        """With ``primitives.grasp_landing: clear``: ``(rotation, row, col) -> bool``, whether
        a grasp there on ``height`` (rotation ``r`` of ``num_rotations``, the networks' count)
        can open so that both pads land clear; with ``enclosing``: ... and something stands
        under the jaw's centre line. The agent skips grasps it refuses. None with ``any``."""
        rule = self.landing_rule()
        return rule(height, num_rotations) if rule is not None else None

    def _after_sim_action(self, scene: Scene, action: Action, success: bool, fault: str | None
                          ) -> tuple[str | None, int]:
        """Detect and recover simulator faults, else take out what the grasp removed; returns
        ``(fault, objects removed)``.

        A grasp removes every object it lifted ``scene.lifted_height`` above the table that is
        still up or has left the workspace: an object that slipped from the fingers on the way
        home counts as removed wherever it landed (VPG and the paper count a lifted object as
        picked); one that fell back inside the workspace stays in the scene."""
        lifted = scene.lifted_since_watch()
        scene_fault = scene.check_fault()
        if scene_fault is not None or fault is not None:
            scene.recover()
            return (fault if fault is not None else f"simulator fault: {scene_fault}"), 0
        removed = 0
        if action.primitive == "grasp":
            if lifted:
                inside = set(scene.in_workspace())
                for name in lifted:
                    if name not in inside:
                        scene.remove(name)
                        removed += 1
            removed += int(scene.remove_lifted())
            if removed or success:
                self.gripper.open()
        return None, removed
