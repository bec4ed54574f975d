"""The objects on the table: drop, place, count, remove, detect and recover from faults.

How a scene changes its objects (chosen by measurement: docs/PERFORMANCE_NOTES.md, "Scenes"):
a new set of objects (``reset``/``place``) rebuilds the model from the world's base ``MjSpec``
plus one free body per object and compiles it, so the model holds exactly the objects of the
scene (no parked pool of bodies slowing every collision pass) and a seed gives the same model
and the same scene bit for bit. A grasped object is *parked* instead (moved onto the table plane
2 m away, out of the camera's view, where it touches only the table and soon sleeps): removal
happens after every successful grasp, and parking costs nothing where a rebuild would not.
Objects that bounce off the workspace during a drop are dropped again (as VPG re-drops), so a
fresh scene has all of its objects over the workspace.

Dropping: objects keep the random orientation of their specs; each one, in turn, starts
``drop_clearance`` above the highest box under its footprint, at whichever of a few seeded
candidate positions (its spec's x, y first) starts lowest, so no two bounding boxes overlap and
piles stay low, then the physics runs until every object is slower than ``settle_speed`` (mean
speed over 0.1 s windows: the soft contacts of a resting block chatter at a few mm/s for single
steps, which a window averages out, while real creep does not). MuJoCo's island sleeping
(``physics.sleep``) then freezes resting islands until something touches them.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from pushgrasp.hal.interfaces import SceneSampler
from pushgrasp.hal.sim.mjcf import add_object
from pushgrasp.hal.sim.model import (
    COLLIDE_OBJECT,
    COLLIDE_TABLE,
    OBJECT_AFFINITY,
    OBJECT_BODY_PREFIX,
    SimulationFault,
)
from pushgrasp.hal.sim.physics import SimPhysics
from pushgrasp.hal.sim.rotations import euler_to_matrix, matrix_to_quat
from pushgrasp.hal.sim.samplers import RandomDrop, TestCase

log = logging.getLogger(__name__)

PARK_X = 2.0  # m: removed objects are parked on the table plane from here on, far out of view


DROP_ATTEMPTS = 3  # random drops tried when a fault cuts the settle short


@dataclass
class SceneObject:
    """One object of the current scene."""

    name: str
    spec: Any  # objects.ObjectSpec
    body_id: int
    qpos_adr: int
    dof_adr: int
    radius: float  # m, bounding sphere about the body origin
    removed: bool = False


def pose_matrix(pose: Any) -> np.ndarray:
    """A 4x4 pose from a 4x4 array or a ``(position, euler)`` pair (the object library's
    extrinsic x-y-z Euler angles)."""
    if np.shape(pose) == (4, 4):
        T = np.asarray(pose, dtype=float)
    else:
        try:
            pos, euler = pose
            pos = np.asarray(pos, dtype=float).reshape(3)
            euler = np.asarray(euler, dtype=float).reshape(3)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"object pose must be a 4x4 matrix or (position xyz, euler xyz), "
                             f"got {pose!r}") from exc
        T = np.eye(4)
        T[:3, :3] = euler_to_matrix(euler)
        T[:3, 3] = pos
    if not np.all(np.isfinite(T)):
        raise ValueError(f"object pose has non-finite entries: {T.tolist()}")
    return T


def _spec_matrix(spec: Any) -> np.ndarray:
    for attr in ("matrix", "transform", "pose_matrix"):
        fn = getattr(spec, attr, None)
        if callable(fn):
            return np.asarray(fn(), dtype=float)
    return pose_matrix(spec.pose)


class Scene:
    """Scene manager of a ``SimWorld`` (``world.scene``)."""

    def __init__(self, world: SimPhysics) -> None:
        self._world = world
        self.objects: list[SceneObject] = []
        self.last_fault: str | None = None
        self.settled: bool = True
        self.settle_time: float = 0.0
        self.settle_fault: str | None = None  # the fault that cut the last settle short, if any
        # how the scene was last made, for recover(): the sampler and its generator
        self._last: tuple[SceneSampler, np.random.Generator | None] = (RandomDrop(0), None)
        self._watch: tuple[list[SceneObject], np.ndarray] | None = None

    @property
    def world(self) -> SimPhysics:
        """The physics the scene's objects live in (its ``model`` and ``data``)."""
        return self._world

    # -- building --------------------------------------------------------------------------
    def reset(self, sampler: SceneSampler | int, rng: np.random.Generator | None = None) -> None:
        """Make a new scene with ``sampler`` (``samplers``: ``RandomDrop``, ``BorderDrop``,
        ``PackedGrid``, ``TestCase``; a number ``n``: ``RandomDrop(n)``, ``n`` training blocks)
        drawing from ``rng`` (default: the world's), and let it settle.

        Dropped objects fall from their stacked start poses; a fault while they settle drops
        them all again (up to ``DROP_ATTEMPTS`` times); those that bounce out of the workspace
        are dropped again. Placed objects (packed grids, test cases) start at their poses; a test
        case's overlaps and a settle that never ends raise ``TestCaseError`` (see ``place``)."""
        if isinstance(sampler, int | np.integer):
            sampler = RandomDrop(int(sampler))
        rng = self._world.rng if rng is None else rng
        specs = list(sampler.draw(rng, self._world.workspace))
        if not sampler.dropped:
            self._build(specs, check=sampler.checked)
            self._last = (sampler, rng)
            return
        for attempt in range(1, DROP_ATTEMPTS + 1):
            self._build(specs, drop_rng=rng)
            if self.settle_fault is None:
                break
            # blocks landing on the pile can overlap past fault_penetration for a step: the
            # settle stopped with objects still in the air, which would go on falling (some out
            # of the workspace) during the first action; drop them all again
            then = "dropping them again" if attempt < DROP_ATTEMPTS else "keeping this drop"
            log.warning("scene: %s while %d dropped objects settled (attempt %d of %d); %s",
                        self.settle_fault, sampler.n_objects, attempt, DROP_ATTEMPTS, then)
        self._last = (sampler, rng)

    def place(self, specs: Sequence[Any], settle: bool = True) -> None:
        """Place exactly ``specs`` (e.g. from a test-case file) at their poses, then settle:
        ``reset(TestCase(specs))``.

        Before any physics step, an object that overlaps another or the table by more than
        ``scene.max_overlap`` raises ``TestCaseError`` naming both (by each spec's ``source``,
        e.g. ``case.txt:7``); a settle that does not come to rest within
        ``scene.settle_max_time`` raises it too (naming the objects still moving)."""
        case = TestCase(tuple(specs))
        self._build(case.draw(), settle=settle, check=True)
        self._last = (case, None)

    def _build(self, specs: list, settle: bool = True,
               drop_rng: np.random.Generator | None = None, check: bool = False) -> None:
        """Compile ``specs`` into the world; with ``drop_rng``, drop them from above at places
        drawn from it, else place them at their specs' poses."""
        w = self._world
        spec = w.base_spec.copy()
        poses = [_spec_matrix(s) for s in specs]
        if drop_rng is not None:
            for T in poses:
                T[2, 3] = 1.0  # replaced by _stack_drop_heights
        names = []
        for i, (s, T) in enumerate(zip(specs, poses, strict=True)):
            name = f"{OBJECT_BODY_PREFIX}{i}"
            body = spec.worldbody.add_body()
            body.name = name
            body.pos = T[:3, 3].tolist()
            body.quat = matrix_to_quat(T[:3, :3]).tolist()
            joint = body.add_freejoint()
            joint.name = f"{name}_free"
            add_object(body, s)
            if not list(body.geoms):
                raise ValueError(f"object library added no geometry for {s!r}")
            for g in body.geoms:
                g.contype = COLLIDE_OBJECT
                g.conaffinity = OBJECT_AFFINITY
            names.append(name)
        w.after_step, self._watch = None, None  # a lift watch does not survive a rebuild
        w.install_model(spec.compile())
        m, d = w.model, w.data
        self.objects = []
        for name, s in zip(names, specs, strict=True):
            b = m.body(name).id
            jnt = m.body_jntadr[b]
            geoms = range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])
            radius = max(float(np.linalg.norm(m.geom_pos[g]) + m.geom_rbound[g]) for g in geoms)
            self.objects.append(SceneObject(name, s, b, int(m.jnt_qposadr[jnt]),
                                            int(m.jnt_dofadr[jnt]), radius))
        w.reset_robot()
        if drop_rng is not None:
            self._stack_drop_heights(drop_rng)
        mujoco.mj_forward(m, d)
        self.last_fault = None
        if check:
            self._check_overlaps()
        if settle:
            self.settled = self.settle()
            if check and not self.settled:
                self._raise_unsettled()
            if drop_rng is not None:
                self._redrop_outside(drop_rng)
            if not self.settled:
                log.warning("scene: the objects did not come to rest within %.1f s of settling",
                            w.cfg.scene.settle_max_time)

    def _label(self, i: int) -> str:
        o = self.objects[i]
        source = getattr(o.spec, "source", None)
        shape = getattr(o.spec, "shape", o.name)
        return f"{source} ({shape})" if source else f"{o.name} ({shape})"

    def _check_overlaps(self) -> None:
        """Raise ``TestCaseError`` if, as placed, an object penetrates another object or the
        table by more than ``scene.max_overlap`` (MuJoCo's contact depths; no step taken)."""
        from pushgrasp.hal.sim.testcases import TestCaseError

        m, d = self._world.model, self._world.data
        limit = float(self._world.cfg.scene.max_overlap)
        index = {o.body_id: i for i, o in enumerate(self.objects)}
        worst: dict[tuple[int, int], float] = {}
        for k in range(d.ncon):
            c = d.contact[k]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if b1 not in index and b2 not in index:
                continue
            i, j = index.get(b1, -1), index.get(b2, -1)
            key = (min(i, j), max(i, j)) if i >= 0 and j >= 0 else (max(i, j), -1)
            worst[key] = max(worst.get(key, 0.0), -float(c.dist))
        bad = sorted(((depth, key) for key, depth in worst.items() if depth > limit),
                     reverse=True)
        if bad:
            depth, (i, j) = bad[0]
            other = "the table" if j < 0 else self._label(j)
            more = f" (and {len(bad) - 1} more overlapping pairs)" if len(bad) > 1 else ""
            raise TestCaseError(f"{self._label(i)} overlaps {other} by {depth * 1000:.1f} mm as "
                                f"placed, more than {limit * 1000:.0f} mm{more}; move them apart "
                                f"(positions are object centres, R = Rx Ry Rz)")

    def _raise_unsettled(self) -> None:
        from pushgrasp.hal.sim.testcases import TestCaseError

        speeds = self.window_speeds(0.1)
        s = self._world.cfg.scene
        moving = [self._label(self.objects.index(o)) for o, v in
                  zip(self.live_objects(), speeds, strict=True) if v >= s.settle_speed]
        fault = self.check_fault()
        why = f"a simulation fault ({fault})" if fault else f"still moving: {', '.join(moving)}"
        raise TestCaseError(f"the placed objects did not come to rest within "
                            f"{s.settle_max_time} s ({why}); check their poses")

    def _redrop_outside(self, rng: np.random.Generator, rounds: int = 3) -> None:
        """As VPG does, drop again the objects that bounced out of the workspace (up to
        ``rounds`` times); any still outside are taken out of the scene, so a fresh scene has
        all its objects over the workspace."""
        for _ in range(rounds):
            out = set(self.objects_out())
            if not out:
                return
            idx = [i for i, o in enumerate(self.objects) if o.name in out]
            self._stack_drop_heights(rng, idx)
            mujoco.mj_forward(self._world.model, self._world.data)
            self.settled = self.settle()
        for name in self.objects_out():
            self.remove(name)

    def _object_aabbs(self) -> np.ndarray:
        """(n, 2, 3) world-frame axis-aligned boxes (min, max) of the objects."""
        m, d = self._world.model, self._world.data
        out = np.empty((len(self.objects), 2, 3))
        for i, o in enumerate(self.objects):
            lo = np.full(3, np.inf)
            hi = np.full(3, -np.inf)
            for g in range(m.body_geomadr[o.body_id], m.body_geomadr[o.body_id]
                           + m.body_geomnum[o.body_id]):
                R = d.geom_xmat[g].reshape(3, 3)
                c = d.geom_xpos[g] + R @ m.geom_aabb[g, :3]
                h = np.abs(R) @ m.geom_aabb[g, 3:]
                lo = np.minimum(lo, c - h)
                hi = np.maximum(hi, c + h)
            out[i] = lo, hi
        return out

    def _stack_drop_heights(self, rng: np.random.Generator,
                            which: list[int] | None = None) -> None:
        """Give each object (in order) a drop pose whose box clears everything placed before
        by ``drop_clearance``: of ``drop_candidates`` positions (the spec's own x, y first, the
        rest uniform over the drop area, drawn from ``rng``) the one that starts lowest wins.
        Low piles land gently: fewer objects bounce out of the workspace, they settle sooner.
        ``which``: indices of the objects to (re)drop, the others stay as they are (default:
        all, in order). In the first drop (``which`` None) a spec marked ``keep_xy`` starts at
        its own x, y, wherever that is (a border object); a re-drop searches as for any other."""
        w = self._world
        m, d = w.model, w.data
        mujoco.mj_kinematics(m, d)
        boxes = self._object_aabbs()
        s = w.cfg.scene
        ws = w.workspace
        z_table = ws.z_table
        first_drop = which is None
        if which is None:
            which = list(range(len(self.objects)))
        placed = [i for i, o in enumerate(self.objects) if i not in which and not o.removed]
        for i in which:
            o = self.objects[i]
            lo0, hi0 = boxes[i]
            centre = 0.5 * (lo0[:2] + hi0[:2])
            half = 0.5 * (hi0[:2] - lo0[:2])
            x_lo = ws.x_min + s.drop_margin + half[0]
            x_hi = max(ws.x_max - s.drop_margin - half[0], x_lo)
            y_lo = ws.y_min + s.drop_margin + half[1]
            y_hi = max(ws.y_max - s.drop_margin - half[1], y_lo)
            if first_drop and getattr(o.spec, "keep_xy", False):
                candidates = [centre]
            else:
                candidates = [np.clip(centre, [x_lo, y_lo], [x_hi, y_hi])]
                for _ in range(max(0, int(s.drop_candidates) - 1)):
                    candidates.append(np.array([rng.uniform(x_lo, x_hi),
                                                rng.uniform(y_lo, y_hi)]))
            best = None
            for c in candidates:
                lo = np.array([c[0] - half[0], c[1] - half[1]])
                hi = np.array([c[0] + half[0], c[1] + half[1]])
                floor = z_table
                for j in placed:
                    lo_j, hi_j = boxes[j]
                    if lo[0] < hi_j[0] and lo_j[0] < hi[0] and lo[1] < hi_j[1] and lo_j[1] < hi[1]:
                        floor = max(floor, hi_j[2])
                if best is None or floor < best[0] - 1e-12:
                    best = (floor, c)
            assert best is not None  # candidates always holds the (clipped) centre
            floor, c = best
            shift = np.array([c[0] - centre[0], c[1] - centre[1],
                              floor + s.drop_clearance - lo0[2]])
            d.qpos[o.qpos_adr:o.qpos_adr + 3] += shift
            d.qvel[o.dof_adr:o.dof_adr + 6] = 0.0
            boxes[i] += shift
            placed.append(i)

    def settle(self, max_time: float | None = None) -> bool:
        """Step (arm holding still) until every object moves slower than ``scene.settle_speed``
        averaged over 0.1 s windows (contact chatter of a resting block reaches a few mm/s for
        a step or two and averages out; creep does not); True if that happened within
        ``max_time`` (default ``scene.settle_max_time``) s. A fault stops it early (False, the
        fault in ``settle_fault``)."""
        w = self._world
        s = w.cfg.scene
        max_time = s.settle_max_time if max_time is None else float(max_time)
        t0 = w.data.time
        ok = False
        self.settle_fault = None
        while w.data.time - t0 < max_time - 1e-9:
            try:
                speeds = self.window_speeds(0.1)
            except SimulationFault as exc:
                self.settle_fault = str(exc)  # recover() rebuilds the scene
                break
            self.settle_fault = self.check_fault()
            if self.settle_fault is not None:
                break
            if w.data.time - t0 >= s.settle_min_time and (speeds.max(initial=0.0)
                                                          < s.settle_speed):
                ok = True
                break
        self.settle_time = float(w.data.time - t0)
        return ok

    def window_speeds(self, window: float) -> np.ndarray:
        """Step ``window`` s (arm holding) and return each live object's mean speed over it:
        (displacement of its origin + rotation angle x bounding radius) / window, m/s."""
        w = self._world
        before = self.object_poses()
        w.step(max(1, int(round(window / w.model.opt.timestep))))
        after = self.object_poses()
        out = []
        for o in self.live_objects():
            a, b = before[o.name], after[o.name]
            cos = np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
            moved = np.linalg.norm(b[:3, 3] - a[:3, 3]) + float(np.arccos(cos)) * o.radius
            out.append(moved / window)
        return np.array(out)

    # -- queries ---------------------------------------------------------------------------
    def live_objects(self) -> list[SceneObject]:
        return [o for o in self.objects if not o.removed]

    def object_speeds(self) -> np.ndarray:
        """Upper bound of the instantaneous point speed (m/s) of each live object: |v| + |w| r
        (what the fault check uses; see ``window_speeds`` for how fast objects really drift)."""
        d = self._world.data
        out = []
        for o in self.live_objects():
            v = d.qvel[o.dof_adr:o.dof_adr + 6]
            out.append(float(np.linalg.norm(v[:3]) + np.linalg.norm(v[3:]) * o.radius))
        return np.array(out)

    def object_poses(self) -> dict[str, np.ndarray]:
        """4x4 pose in base of every object still in the scene (removed ones excluded), read
        from the free joints, so it is current even right after a state edit."""
        d = self._world.data
        poses = {}
        for o in self.live_objects():
            qpos = d.qpos[o.qpos_adr:o.qpos_adr + 7]
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, qpos[3:] / np.linalg.norm(qpos[3:]))
            T = np.eye(4)
            T[:3, :3] = R.reshape(3, 3)
            T[:3, 3] = qpos[:3]
            poses[o.name] = T
        return poses

    def object_boxes(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World-frame axis-aligned bounding box ``(min xyz, max xyz)`` of every live object
        (from its geoms' boxes: conservative for round shapes)."""
        self._world.sync()
        boxes = self._object_aabbs()
        return {o.name: (boxes[i, 0].copy(), boxes[i, 1].copy())
                for i, o in enumerate(self.objects) if not o.removed}

    def object_centres(self) -> dict[str, np.ndarray]:
        """Base-frame position of every live object's frame origin (the object library puts it
        at the bounding-box centre), read from the free joints."""
        d = self._world.data
        return {o.name: d.qpos[o.qpos_adr:o.qpos_adr + 3].copy() for o in self.live_objects()}

    def in_workspace(self) -> list[str]:
        """Names of the objects whose centre lies inside the workspace box: over its x-y square
        (grown by ``scene.out_margin``), above the table surface and below its ceiling
        (``z_table + z_max``). An object that fell through the table or was thrown above the
        ceiling is not inside."""
        ws = self._world.workspace
        grow = -float(self._world.cfg.scene.out_margin)
        return [n for n, c in self.object_centres().items()
                if ws.contains(c[0], c[1], margin=grow)
                and ws.z_table <= c[2] <= ws.z_table + ws.z_max]

    def count_in_workspace(self) -> int:
        return len(self.in_workspace())

    def objects_out(self) -> list[str]:
        """Names of live objects pushed out of the workspace (or off the table)."""
        inside = set(self.in_workspace())
        return [o.name for o in self.live_objects() if o.name not in inside]

    # -- lifts -----------------------------------------------------------------------------
    def watch_lifts(self) -> None:
        """Start recording, at every physics step, which live objects rise ``lifted_height``
        above the table (a grasp lifted them): :meth:`lifted_since_watch` reads the record.
        An object lifted and then dropped on the way home is known this way wherever it lands."""
        w = self._world
        limit = w.workspace.z_table + w.cfg.scene.lifted_height
        live = self.live_objects()
        adr = np.array([o.qpos_adr + 2 for o in live], dtype=int)
        lifted = np.zeros(len(live), dtype=bool)
        qpos = w.data.qpos

        def record() -> None:
            np.logical_or(lifted, qpos[adr] > limit, out=lifted)

        record()
        self._watch = (live, lifted)
        w.after_step = record

    def lifted_since_watch(self) -> list[str]:
        """Stop the watch of :meth:`watch_lifts`; names of the objects lifted since it began
        (still in the scene: removing them is the caller's choice)."""
        self._world.after_step = None
        watch, self._watch = self._watch, None
        if watch is None:
            return []
        live, lifted = watch
        return [o.name for o, up in zip(live, lifted, strict=True) if up and not o.removed]

    # -- changes ---------------------------------------------------------------------------
    def remove_lifted(self) -> int:
        """Park every object whose centre is ``scene.lifted_height`` above the table (a
        successful grasp); return how many were removed."""
        w = self._world
        limit = w.workspace.z_table + w.cfg.scene.lifted_height
        centres = self.object_centres()
        lifted = [o for o in self.live_objects() if centres[o.name][2] > limit]
        for o in lifted:
            self.remove(o.name)
        return len(lifted)

    def remove(self, name: str) -> None:
        """Take object ``name`` out of the scene (parked on the table plane far out of sight)."""
        w = self._world
        m, d = w.model, w.data
        match = [o for o in self.objects if o.name == name and not o.removed]
        if not match:
            raise KeyError(f"no object {name!r} in the scene; live: "
                           f"{[o.name for o in self.live_objects()]}")
        o = match[0]
        slot = sum(1 for x in self.objects if x.removed)
        sx, sy = PARK_X + 0.3 * (slot // 10), -1.35 + 0.3 * (slot % 10)
        d.qpos[o.qpos_adr:o.qpos_adr + 3] = [sx, sy, w.workspace.z_table + o.radius + 0.002]
        d.qpos[o.qpos_adr + 3:o.qpos_adr + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[o.dof_adr:o.dof_adr + 6] = 0.0
        for g in range(m.body_geomadr[o.body_id], m.body_geomadr[o.body_id]
                       + m.body_geomnum[o.body_id]):
            m.geom_conaffinity[g] = COLLIDE_TABLE  # parked objects ignore each other
        o.removed = True
        mujoco.mj_forward(m, d)

    # -- faults ----------------------------------------------------------------------------
    def check_fault(self) -> str | None:
        """A description of a simulation fault (NaN state, exploding velocity, deep
        penetration), or None."""
        w = self._world
        fault = w.state_fault()
        if fault is not None:
            return fault
        for o, v in zip(self.live_objects(), self.object_speeds(), strict=True):
            if v > w.cfg.scene.fault_speed:
                return f"exploding velocity: {o.name} at {v:.1f} m/s"
        return w.motion_fault()

    def recover(self) -> str | None:
        """Rebuild the scene the way it was last made (the same sampler and generator: the same
        count, shapes, orientations, border share and layout, a new draw; a test case: the same
        objects) after a fault; returns the fault that was recovered from."""
        fault = self.check_fault()
        self.last_fault = fault
        sampler, rng = self._last
        self.reset(sampler, rng)
        self.last_fault = fault
        return fault
