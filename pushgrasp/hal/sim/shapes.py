"""The shape library: the training blocks and the paper's novel objects, generated in code.

Nothing is downloaded. Each shape is a short list of collision primitives (boxes, cylinders,
capsules) or small convex meshes built here (``half_cylinder``, ``triangular_prism``, the
pieces of the ``arch``), with a target mass, a sliding friction and a contact dimension.

The 8 training blocks stand for VPG's block meshes ``0.obj`` .. ``8.obj`` (``ShapeInfo.vpg_mesh``)
and have their geometry within 1 mm (every mesh vertex within 1 mm of the shape's surface,
extents within 1 mm; tested against the meshes): the prism's profile and the arch's half-round
opening are read from the meshes, ``2.obj`` is a 5 x 5 x 2.5 cm plate (the name
``convex_slab`` is kept for configs and files that use it). VPG's meshes bevel every edge by
2 mm; the library keeps sharp edges (box-box contacts are MuJoCo's fastest and steadiest).

Conventions chosen here (the paper and VPG leave them open):

* Every shape's frame sits at the centre of its axis-aligned bounding box, and the identity
  orientation is a stable resting pose with z up (a standing cube, cylinder and tall cuboid, a flat
  cuboid, a prism on its rectangular face, an arch on its two legs, a bottle, banana, screwdriver,
  scissors, fork and wrench lying on the table, cups standing upright). So an object resting at
  identity has its centre at ``z = half_extents[2]`` above the table.
* Masses follow the materials (wooden toy blocks at about 600 kg/m^3; a plastic bottle, paper
  cups, a banana, a screwdriver, scissors, a steel fork and wrench); each geom's density is set so
  the object's total mass equals ``ShapeInfo.mass`` and MuJoCo computes the inertia from the geoms.
* Friction: 0.6 for the blocks, 0.35-0.6 for the novel objects (metal tools and the bottle are
  slippery). Round objects (cylinder, bottle, banana, screwdriver) use ``condim=6`` with a small
  rolling friction (2 mm) so a cylinder that lands on its side stops rolling; the others use
  ``condim=4`` (torsional friction keeps a grasped
  object from spinning between the fingers). Collision geometry is kept to <= 7 geoms per object.
* The cups' walls are 8 flat staves (6 mm: thinner staves let a face-on pinch slip through MuJoCo's
  box-box contact) over a base disc; the scissors' finger rings are solid discs.

Placing a shape is ``objects.ObjectSpec``; its geoms go into a MuJoCo body with ``mjcf.add_object``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np


def _axis_quat(axis: str, angle: float = math.pi / 2) -> tuple[float, float, float, float]:
    """Quaternion turning a geom's local z axis onto ``axis`` ('x' or 'y'), or about z."""
    h = 0.5 * angle
    if axis == "x":  # rotate about y by +90 deg: local z -> +x
        return (math.cos(h), 0.0, math.sin(h), 0.0)
    if axis == "y":  # rotate about x by -90 deg: local z -> +y
        return (math.cos(h), -math.sin(h), 0.0, 0.0)
    if axis == "z":  # yaw by ``angle``
        return (math.cos(h), 0.0, 0.0, math.sin(h))
    raise ValueError(axis)



# --------------------------------------------------------------------------------------------
# Geometry of one shape: a list of parts
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Part:
    """One collision geom of a shape, in the shape's frame."""

    kind: str  # "box" | "cylinder" | "capsule" | "mesh"
    size: tuple[float, ...] = ()  # MuJoCo sizes: box half-extents; cylinder/capsule (r, half-len)
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: tuple[tuple[float, float, float], ...] = ()  # mesh only, convex, shape frame
    faces: tuple[tuple[int, int, int], ...] = ()  # mesh only, outward (counter-clockwise)

    @property
    def volume(self) -> float:
        if self.kind == "box":
            return 8.0 * self.size[0] * self.size[1] * self.size[2]
        if self.kind == "cylinder":
            return math.pi * self.size[0] ** 2 * 2.0 * self.size[1]
        if self.kind == "capsule":
            r, h = self.size[0], self.size[1]
            return math.pi * r * r * 2.0 * h + 4.0 / 3.0 * math.pi * r ** 3
        if self.kind == "mesh":
            v = np.asarray(self.vertices)
            f = np.asarray(self.faces)
            return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
                         / 6.0)
        raise ValueError(f"unknown part kind {self.kind!r}")


def _prism_mesh(polygon: Sequence[tuple[float, float]], half_depth: float, plane: str
                ) -> tuple[tuple, tuple]:
    """A convex right prism: ``polygon`` (counter-clockwise, convex) extruded by +-half_depth.

    ``plane="xy"``: polygon in (x, y), extruded along z. ``plane="xz"``: polygon in (x, z),
    extruded along y.
    """
    n = len(polygon)
    verts = []
    for side in (-1.0, 1.0):
        for a, b in polygon:
            if plane == "xy":
                verts.append((a, b, side * half_depth))
            else:
                verts.append((a, side * half_depth, b))
    faces = []
    # Caps: fan triangulation.
    for i in range(1, n - 1):
        faces.append((0, i + 1, i))  # the "-" cap
        faces.append((n, n + i, n + i + 1))  # the "+" cap
    # Sides.
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, n + j))
        faces.append((i, n + j, n + i))
    # Orientation depends on the handedness of the extrusion axis; fix it by the sign of the volume.
    v = np.asarray(verts)
    f = np.asarray(faces)
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
    if vol < 0:
        faces = [(a, c, b) for a, b, c in faces]
    return tuple(verts), tuple(faces)


def _mesh_part(polygon, half_depth, plane) -> Part:
    verts, faces = _prism_mesh(polygon, half_depth, plane)
    return Part("mesh", vertices=verts, faces=faces)


def _cup_parts(radius: float, height: float, wall: float = 0.006, base: float = 0.005,
               n: int = 8) -> list[Part]:
    """An open cup standing on its base: a base disc and ``n`` wall staves (above the base);
    ``base=0``: an open ring (no base disc), the staves standing on the table."""
    h = 0.5 * height
    parts = [Part("cylinder", (radius, 0.5 * base), (0.0, 0.0, -h + 0.5 * base))] if base else []
    chord_half = radius * math.tan(math.pi / n)
    stave_h = 0.5 * (height - base)
    zc = -h + base + stave_h
    for k in range(n):
        a = 2 * math.pi * k / n
        r = radius - 0.5 * wall
        parts.append(Part("box", (0.5 * wall, chord_half, stave_h),
                          (r * math.cos(a), r * math.sin(a), zc), _axis_quat("z", a)))
    return parts


def _box_container_parts(length: float, width: float, height: float, wall: float = 0.005,
                         base: float = 0.005) -> list[Part]:
    """An open rectangular container standing on its base: a base plate and four walls."""
    hx, hy, h = 0.5 * length, 0.5 * width, 0.5 * height
    wall_h = 0.5 * (height - base)
    zc = -h + base + wall_h
    return [Part("box", (hx, hy, 0.5 * base), (0.0, 0.0, -h + 0.5 * base)),
            Part("box", (0.5 * wall, hy, wall_h), (hx - 0.5 * wall, 0.0, zc)),
            Part("box", (0.5 * wall, hy, wall_h), (-hx + 0.5 * wall, 0.0, zc)),
            Part("box", (hx - wall, 0.5 * wall, wall_h), (0.0, hy - 0.5 * wall, zc)),
            Part("box", (hx - wall, 0.5 * wall, wall_h), (0.0, -hy + 0.5 * wall, zc))]


def _banana_parts() -> list[Part]:
    """A curved banana: 5 capsules along a 10 cm-radius arc in the table plane, thickest mid."""
    R, span, n = 0.10, math.radians(100.0), 5
    radii = [0.012, 0.0155, 0.017, 0.0155, 0.012]
    angles = [-0.5 * span + span * (k + 0.5) / n for k in range(n)]
    seg_half = R * span / n * 0.5
    pts = [(R * math.sin(a), -R * math.cos(a)) for a in angles]  # arc bulging to -y
    zmax = max(radii)
    parts = []
    for (x, y), a, r in zip(pts, angles, radii, strict=True):
        # Capsule axis along the arc tangent (direction (cos a, sin a)), lying at the height
        # where its underside touches the table.
        yaw = a
        q_yaw = np.array(_axis_quat("z", yaw))
        q_x = np.array(_axis_quat("x"))
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, q_yaw, q_x)
        parts.append(Part("capsule", (r, max(seg_half - 0.3 * r, 0.004)), (x, y, r - zmax),
                          (float(q[0]), float(q[1]), float(q[2]), float(q[3]))))
    return _centre(parts)


def _centre(parts: list[Part]) -> list[Part]:
    """Shift parts so the bounding box of their (approximate) extents is centred at the origin."""
    lo, hi = _parts_bounds(parts)
    c = 0.5 * (lo + hi)
    return [Part(p.kind, p.size, tuple(np.asarray(p.pos) - c), p.quat,
                 tuple(tuple(np.asarray(v) - c) for v in p.vertices), p.faces) for p in parts]


def _part_points(p: Part) -> np.ndarray:
    """Points whose hull bounds the part (corners of its local bounding box), in the shape frame."""
    if p.kind == "mesh":
        return np.asarray(p.vertices)
    if p.kind == "box":
        ext = np.asarray(p.size)
    elif p.kind == "cylinder":
        ext = np.array([p.size[0], p.size[0], p.size[1]])
    else:  # capsule
        ext = np.array([p.size[0], p.size[0], p.size[1] + p.size[0]])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * ext
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(p.quat, dtype=np.float64))
    return corners @ R.reshape(3, 3).T + np.asarray(p.pos)


def _parts_bounds(parts: Sequence[Part]) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([_part_points(p) for p in parts])
    return pts.min(axis=0), pts.max(axis=0)


# --------------------------------------------------------------------------------------------
# The library
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShapeInfo:
    """Metadata of one library shape (SI units)."""

    name: str
    # "block" (training, VPG's) | "toy" (training, not blocks) | "novel" (Table 4) | "heldout"
    # (novel, for choosing settings)
    category: str
    half_extents: tuple[float, float, float]  # of the bounding box at identity orientation
    mass: float  # kg
    friction: float  # sliding friction coefficient
    parts: tuple[Part, ...] = field(repr=False, default=())
    condim: int = 4
    rolling_friction: float = 0.0  # m, used with condim 6
    vpg_mesh: str | None = None  # VPG's block mesh name, e.g. "4.obj"
    description: str = ""
    upright: bool = False  # dropped at its resting pose (a random yaw) even among random drops

    @property
    def size(self) -> tuple[float, float, float]:
        """Full bounding-box size (m) at identity orientation."""
        hx, hy, hz = self.half_extents
        return (2.0 * hx, 2.0 * hy, 2.0 * hz)

    @property
    def bounding_radius(self) -> float:
        """Radius of the sphere around the frame origin that contains the shape."""
        return float(np.linalg.norm(self.half_extents))

    @property
    def volume(self) -> float:
        return float(sum(p.volume for p in self.parts))


def _shape(name, category, parts, mass, friction, *, condim=4, rolling=0.0, vpg=None, desc="",
           upright=False) -> ShapeInfo:
    parts = tuple(parts)
    lo, hi = _parts_bounds(parts)
    if not np.allclose(lo, -hi, atol=1e-9):
        raise AssertionError(f"shape {name} is not centred: {lo} {hi}")
    half_extents = (float(hi[0]), float(hi[1]), float(hi[2]))
    return ShapeInfo(name, category, half_extents, mass, friction, parts, condim, rolling, vpg,
                     desc, upright)


def _half_cylinder_polygon(r: float, n: int = 10) -> list[tuple[float, float]]:
    """Half disc of radius r, flat side down, centred on its bounding box (x, z)."""
    pts = [(r * math.cos(math.pi * k / n), r * math.sin(math.pi * k / n) - 0.5 * r)
           for k in range(n + 1)]
    return pts  # counter-clockwise from (r, -r/2) over the top to (-r, -r/2)


# VPG's 0.obj in its x-z plane (m, centred on its bounding box): a base band 3.4 mm high under
# 45-degree flanks that meet 3 mm below the apex (read from the mesh's vertices).
_PRISM_PROFILE = [(-0.0467, -0.0243), (0.0467, -0.0243), (0.0467, -0.0209), (0.0015, 0.0243),
                  (-0.0015, 0.0243), (-0.0467, -0.0209)]


def _arch_parts(half_x: float = 0.05, half_y: float = 0.025, half_z: float = 0.025,
                radius: float = 0.025, segments: int = 6) -> list[Part]:
    """VPG's arch (1.obj): a 10 x 5 x 5 cm block less a half-round opening of ``radius`` through
    y, centred on the bottom face. Convex pieces: one per arc segment, each from its chord up to
    the top face; the two outer ones include the legs. The chords lie inside the opening by at
    most ``radius (1 - cos(pi / 2 segments))`` (0.85 mm for 6 segments)."""
    a = [math.pi * k / segments for k in range(segments + 1)]
    arc = [(radius * math.cos(t), -half_z + radius * math.sin(t)) for t in a]
    parts = []
    for k in range(segments):
        (x0, z0), (x1, z1) = arc[k], arc[k + 1]  # x decreases from +radius to -radius
        poly = [(x1, z1), (x0, z0), (x0, half_z), (x1, half_z)]
        if k == 0:  # the +x leg
            poly = [(x0, z0), (half_x, -half_z), (half_x, half_z), (x1, half_z), (x1, z1)]
        elif k == segments - 1:  # the -x leg
            poly = [(x1, z1), (x0, z0), (x0, half_z), (-half_x, half_z), (-half_x, -half_z)]
        parts.append(_mesh_part(poly, half_y, "xz"))
    return parts


def _build_library() -> dict[str, ShapeInfo]:
    lib: list[ShapeInfo] = []
    wood = 600.0  # kg/m^3

    def block(name, parts, vpg, desc, condim=4, rolling=0.0):
        vol = sum(p.volume for p in parts)
        lib.append(_shape(name, "block", parts, round(wood * vol, 4), 0.6, condim=condim,
                          rolling=rolling, vpg=vpg, desc=desc))

    block("cube", [Part("box", (0.025, 0.025, 0.025))], "4.obj", "5 cm cube")
    block("cuboid", [Part("box", (0.05, 0.025, 0.0125))], "3.obj", "10 x 5 x 2.5 cm, lying flat")
    block("tall_cuboid", [Part("box", (0.025, 0.025, 0.05))], "6.obj", "5 x 5 x 10 cm, standing")
    block("cylinder", [Part("cylinder", (0.0225, 0.025))], "8.obj", "d 4.5 x 5 cm, standing",
          condim=6, rolling=0.002)
    block("half_cylinder", [_mesh_part(_half_cylinder_polygon(0.025), 0.025, "xz")], "7.obj",
          "5 x 5 x 2.5 cm, flat side down, axis along y")
    block("triangular_prism", [_mesh_part(_PRISM_PROFILE, 0.025, "xz")], "0.obj",
          "9.34 x 5 x 4.86 cm, a right-angled ridge over a 3.4 mm base band, on its "
          "rectangular face, axis along y")
    block("arch", _arch_parts(), "1.obj",
          "10 x 5 x 5 cm, a half-round opening of radius 2.5 cm through y, on its two legs")
    block("convex_slab", [Part("box", (0.025, 0.025, 0.0125))], "2.obj",
          "5 x 5 x 2.5 cm square plate, lying flat")

    def centred(category, name, parts, mass, friction, desc, condim=4, rolling=0.0,
                upright=False):
        lib.append(_shape(name, category, _centre(list(parts)), mass, friction, condim=condim,
                          rolling=rolling, desc=desc, upright=upright))

    def toy(*args, **kwargs):
        centred("toy", *args, **kwargs)

    # Training toys: objects other than blocks to train on (scenario.shapes=mixed), each unlike
    # every novel and held-out shape: the open containers are square, not round, and stand
    # upright as they are set down (upright=True); the rest drop at random like the blocks.
    toy("square_cup", _box_container_parts(0.065, 0.065, 0.07), 0.05, 0.5,
        "open square cup 6.5 x 6.5 x 7 cm, 5 mm walls, upright", upright=True)
    toy("crate", _box_container_parts(0.09, 0.09, 0.06), 0.09, 0.5,
        "open square crate 9 x 9 x 6 cm, 5 mm walls, upright", upright=True)
    toy("tray", _box_container_parts(0.10, 0.07, 0.035), 0.06, 0.5,
        "open tray 10 x 7 x 3.5 cm, 5 mm walls, upright", upright=True)
    toy("channel", [Part("box", (0.055, 0.025, 0.003), (0.0, 0.0, -0.0145)),
                    Part("box", (0.055, 0.003, 0.0175), (0.0, 0.022, 0.0)),
                    Part("box", (0.055, 0.003, 0.0175), (0.0, -0.022, 0.0))],
        0.07, 0.5, "U-channel 11 x 5 x 3.5 cm, 6 mm walls, open side up", upright=True)
    toy("angle_bracket", [Part("box", (0.05, 0.02, 0.003), (0.0, 0.0, -0.017)),
                          Part("box", (0.05, 0.003, 0.02), (0.0, -0.017, 0.0))],
        0.08, 0.4, "L-profile 10 cm long, legs 4 x 4 cm, 6 mm thick")
    toy("square_rod", [Part("box", (0.075, 0.01, 0.01))], 0.04, 0.5, "square rod 15 x 2 x 2 cm")
    toy("tee", [Part("box", (0.05, 0.012, 0.0075), (0.0, 0.028, 0.0)),
                Part("box", (0.012, 0.028, 0.0075), (0.0, -0.012, 0.0))],
        0.05, 0.5, "flat T 10 x 8 cm, 1.5 cm thick")
    toy("disc", [Part("cylinder", (0.035, 0.0075))], 0.05, 0.5, "flat disc d 7 x 1.5 cm")

    def novel(*args, **kwargs):
        centred("novel", *args, **kwargs)

    # Bottle lying along x: 12 cm body d 6.4 cm, shoulder, neck and cap; 19 cm long.
    rb = 0.032
    novel("bottle", [Part("cylinder", (rb, 0.06), (0.0, 0.0, 0.0), _axis_quat("x")),
                     Part("cylinder", (0.022, 0.012), (0.072, 0.0, 0.0), _axis_quat("x")),
                     Part("cylinder", (0.013, 0.021), (0.105, 0.0, 0.0), _axis_quat("x"))],
          0.12, 0.45, "plastic bottle lying on its side, 19 cm long, d 6.4 cm",
          condim=6, rolling=0.003)
    # Cups keep condim 4: their octagonal walls do not roll, and rolling friction on the flat
    # stave-to-pad contacts let a face-on grasp slip.
    novel("cup_small", _cup_parts(0.030, 0.060), 0.04, 0.5, "open cup d 6 x 6 cm, upright")
    novel("cup_medium", _cup_parts(0.0375, 0.080), 0.06, 0.5, "open cup d 7.5 x 8 cm, upright")
    novel("cup_large", _cup_parts(0.045, 0.095), 0.09, 0.5, "open cup d 9 x 9.5 cm, upright")
    novel("banana", _banana_parts(), 0.12, 0.6, "curved banana, about 18 cm long, d 3.4 cm",
          condim=6, rolling=0.003)
    # Screwdriver along x: handle d 2.8 x 10 cm, shaft d 0.7 x 10 cm, both on one axis.
    novel("screwdriver", [Part("cylinder", (0.014, 0.05), (-0.05, 0.0, 0.0),
                               _axis_quat("x")),
                          Part("capsule", (0.0035, 0.0465), (0.05, 0.0, 0.0),
                               _axis_quat("x"))],
          0.07, 0.5, "screwdriver, 20 cm, handle d 2.8 cm", condim=6, rolling=0.003)
    # Scissors along x: two crossed blades and two solid finger rings (1.2 cm thick).
    blade = 0.045
    yaw = math.radians(7.0)
    novel("scissors", [Part("box", (blade, 0.006, 0.004), (0.03, 0.0, -0.002),
                            _axis_quat("z", yaw)),
                       Part("box", (blade, 0.006, 0.004), (0.03, 0.0, -0.002),
                            _axis_quat("z", -yaw)),
                       Part("cylinder", (0.019, 0.006), (-0.035, 0.021, 0.0)),
                       Part("cylinder", (0.019, 0.006), (-0.035, -0.021, 0.0))],
          0.08, 0.5, "scissors, 17 cm, finger rings 1.2 cm thick")
    # Fork along x: 1 cm-thick handle, a neck and three tines.
    tine = [Part("capsule", (0.0028, 0.016), (0.092, dy, -0.0022), _axis_quat("x"))
            for dy in (-0.009, 0.0, 0.009)]
    novel("fork", [Part("box", (0.055, 0.008, 0.005), (0.0, 0.0, 0.0)),
                   Part("box", (0.012, 0.012, 0.003), (0.066, 0.0, -0.002))] + tine,
          0.05, 0.4, "steel fork, 19 cm, handle 1 cm thick")
    # Adjustable wrench along x: handle, head block and two jaws with an opening along +x.
    novel("adjustable_wrench",
          [Part("box", (0.07, 0.011, 0.005), (0.0, 0.0, -0.002)),
           Part("box", (0.014, 0.025, 0.007), (0.084, 0.0, 0.0)),
           Part("box", (0.011, 0.008, 0.007), (0.109, 0.017, 0.0)),
           Part("box", (0.011, 0.008, 0.007), (0.109, -0.017, 0.0))],
          0.22, 0.35, "steel adjustable wrench, 19 cm, jaw opening 1.8 cm")

    def heldout(*args, **kwargs):
        centred("heldout", *args, **kwargs)

    # Held-out novel shapes: in no test case and never trained on, so that settings for objects
    # other than blocks (hollow, flat, round) can be chosen without looking at Table 4.
    heldout("mug", _cup_parts(0.04, 0.09, n=6) + [Part("box", (0.012, 0.006, 0.028),
                                                       (0.052, 0.0, 0.005))],
            0.2, 0.5, "mug d 8 x 9 cm with a solid handle, upright")
    heldout("bowl", _cup_parts(0.05, 0.05), 0.1, 0.5, "straight-walled bowl d 10 x 5 cm, upright")
    heldout("tape_roll", _cup_parts(0.045, 0.05, wall=0.01, base=0.0, n=6), 0.1, 0.6,
            "roll of tape: a hexagonal ring d 9 x 5 cm, 1 cm wall, no base")
    heldout("can", [Part("cylinder", (0.033, 0.05), (0.0, 0.0, 0.0), _axis_quat("x"))],
            0.15, 0.4, "tin can lying on its side, d 6.6 x 10 cm, axis along x",
            condim=6, rolling=0.003)
    heldout("marker", [Part("capsule", (0.009, 0.055), (0.0, 0.0, 0.0), _axis_quat("x"))],
            0.02, 0.45, "marker pen lying on its side, d 1.8 x 12.8 cm, axis along x",
            condim=6, rolling=0.003)
    heldout("spoon", [Part("box", (0.055, 0.006, 0.003), (0.0, 0.0, -0.001)),
                      Part("cylinder", (0.02, 0.004), (0.07, 0.0, 0.0))],
            0.03, 0.4, "steel spoon, 14.5 cm, a flat 4 cm bowl, 8 mm thick")
    heldout("pliers", [Part("box", (0.045, 0.007, 0.005), (-0.025, 0.012, -0.002),
                            _axis_quat("z", math.radians(-8.0))),
                       Part("box", (0.045, 0.007, 0.005), (-0.025, -0.012, -0.002),
                            _axis_quat("z", math.radians(8.0))),
                       Part("box", (0.025, 0.012, 0.007), (0.045, 0.0, 0.0))],
            0.2, 0.35, "steel pliers, 14 cm, handles apart, 1.4 cm thick")
    heldout("soap_box", [Part("box", (0.045, 0.03, 0.0175))], 0.1, 0.5,
            "cardboard box 9 x 6 x 3.5 cm, lying flat")
    return {s.name: s for s in lib}


SHAPES: dict[str, ShapeInfo] = _build_library()
TRAINING_SHAPES: tuple[str, ...] = tuple(n for n, s in SHAPES.items() if s.category == "block")
NOVEL_SHAPES: tuple[str, ...] = tuple(n for n, s in SHAPES.items() if s.category == "novel")
HELDOUT_SHAPES: tuple[str, ...] = tuple(n for n, s in SHAPES.items() if s.category == "heldout")
TOY_SHAPES: tuple[str, ...] = tuple(n for n, s in SHAPES.items() if s.category == "toy")
# mixed: blocks and toys, each drawn as often as the other (8 of each)
SHAPE_SETS: dict[str, tuple[str, ...]] = {"blocks": TRAINING_SHAPES, "novel": NOVEL_SHAPES,
                                          "heldout": HELDOUT_SHAPES, "toys": TOY_SHAPES,
                                          "mixed": TRAINING_SHAPES + TOY_SHAPES}
