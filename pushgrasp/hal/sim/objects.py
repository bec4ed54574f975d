"""The object library: the training blocks and the paper's novel objects, generated in code.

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
* ``ObjectSpec.euler`` is (rx, ry, rz) in radians, extrinsic x-y-z: ``R = Rz(rz) Ry(ry) Rx(rx)``.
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

``add_object(body, spec)`` builds the geoms in a small child ``MjSpec`` and attaches them to the
free body the scene manager made (``MjsBody.attach_frame``), which copies any mesh assets into
the parent spec under the body's name as prefix, so no access to the parent ``MjSpec`` is needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pushgrasp.workspace import Workspace

# --------------------------------------------------------------------------------------------
# Rotations (extrinsic x-y-z Euler angles)
# --------------------------------------------------------------------------------------------


def euler_to_matrix(euler: Sequence[float]) -> np.ndarray:
    """R = Rz(rz) @ Ry(ry) @ Rx(rx) for ``euler = (rx, ry, rz)`` in radians."""
    rx, ry, rz = (float(a) for a in euler)
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return np.array([
        [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
        [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
        [-sy, cy * sx, cy * cx],
    ])


def matrix_to_euler(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`euler_to_matrix` (ry in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=np.float64)
    ry = math.asin(float(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        rx = math.atan2(R[2, 1], R[2, 2])
        rz = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in rz
        rx = 0.0
        rz = math.atan2(-R[0, 1], R[1, 1])
    return (rx, ry, rz)


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


def euler_to_quat(euler: Sequence[float]) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of the extrinsic x-y-z Euler angles."""
    return _quat_from_matrix(euler_to_matrix(euler))


def _axis_quat(axis: str, angle: float = math.pi / 2) -> list[float]:
    """Quaternion turning a geom's local z axis onto ``axis`` ('x' or 'y'), or about z."""
    h = 0.5 * angle
    if axis == "x":  # rotate about y by +90 deg: local z -> +x
        return [math.cos(h), 0.0, math.sin(h), 0.0]
    if axis == "y":  # rotate about x by -90 deg: local z -> +y
        return [math.cos(h), -math.sin(h), 0.0, 0.0]
    if axis == "z":  # yaw by ``angle``
        return [math.cos(h), 0.0, 0.0, math.sin(h)]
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
                          (r * math.cos(a), r * math.sin(a), zc), tuple(_axis_quat("z", a))))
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
                          tuple(q)))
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
        return tuple(2.0 * h for h in self.half_extents)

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
    return ShapeInfo(name, category, tuple(float(h) for h in hi), mass, friction, parts, condim,
                     rolling, vpg, desc, upright)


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
    novel("bottle", [Part("cylinder", (rb, 0.06), (0.0, 0.0, 0.0), tuple(_axis_quat("x"))),
                     Part("cylinder", (0.022, 0.012), (0.072, 0.0, 0.0), tuple(_axis_quat("x"))),
                     Part("cylinder", (0.013, 0.021), (0.105, 0.0, 0.0), tuple(_axis_quat("x")))],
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
                               tuple(_axis_quat("x"))),
                          Part("capsule", (0.0035, 0.0465), (0.05, 0.0, 0.0),
                               tuple(_axis_quat("x")))],
          0.07, 0.5, "screwdriver, 20 cm, handle d 2.8 cm", condim=6, rolling=0.003)
    # Scissors along x: two crossed blades and two solid finger rings (1.2 cm thick).
    blade = 0.045
    yaw = math.radians(7.0)
    novel("scissors", [Part("box", (blade, 0.006, 0.004), (0.03, 0.0, -0.002),
                            tuple(_axis_quat("z", yaw))),
                       Part("box", (blade, 0.006, 0.004), (0.03, 0.0, -0.002),
                            tuple(_axis_quat("z", -yaw))),
                       Part("cylinder", (0.019, 0.006), (-0.035, 0.021, 0.0)),
                       Part("cylinder", (0.019, 0.006), (-0.035, -0.021, 0.0))],
          0.08, 0.5, "scissors, 17 cm, finger rings 1.2 cm thick")
    # Fork along x: 1 cm-thick handle, a neck and three tines.
    tine = [Part("capsule", (0.0028, 0.016), (0.092, dy, -0.0022), tuple(_axis_quat("x")))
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
    heldout("can", [Part("cylinder", (0.033, 0.05), (0.0, 0.0, 0.0), tuple(_axis_quat("x")))],
            0.15, 0.4, "tin can lying on its side, d 6.6 x 10 cm, axis along x",
            condim=6, rolling=0.003)
    heldout("marker", [Part("capsule", (0.009, 0.055), (0.0, 0.0, 0.0), tuple(_axis_quat("x")))],
            0.02, 0.45, "marker pen lying on its side, d 1.8 x 12.8 cm, axis along x",
            condim=6, rolling=0.003)
    heldout("spoon", [Part("box", (0.055, 0.006, 0.003), (0.0, 0.0, -0.001)),
                      Part("cylinder", (0.02, 0.004), (0.07, 0.0, 0.0))],
            0.03, 0.4, "steel spoon, 14.5 cm, a flat 4 cm bowl, 8 mm thick")
    heldout("pliers", [Part("box", (0.045, 0.007, 0.005), (-0.025, 0.012, -0.002),
                            tuple(_axis_quat("z", math.radians(-8.0)))),
                       Part("box", (0.045, 0.007, 0.005), (-0.025, -0.012, -0.002),
                            tuple(_axis_quat("z", math.radians(8.0)))),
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

# Tableau-10, the palette VPG colours its blocks with (RGB 0-1).
PALETTE: tuple[tuple[float, float, float], ...] = tuple(
    (r / 255.0, g / 255.0, b / 255.0) for r, g, b in [
        (78, 121, 167), (89, 161, 79), (156, 117, 95), (242, 142, 43), (237, 201, 72),
        (186, 176, 172), (255, 87, 89), (176, 122, 161), (118, 183, 178), (255, 157, 167)])


# --------------------------------------------------------------------------------------------
# Object specs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectSpec:
    """One object to place: library shape, RGB colour (0-1), position (m) and Euler angles (rad).

    ``position`` is the shape frame's origin (its bounding-box centre) in the robot base frame;
    ``euler`` = (rx, ry, rz), extrinsic x-y-z (``R = Rz Ry Rx``).
    """

    shape: str
    color: tuple[float, float, float]
    position: tuple[float, float, float]
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # where the object came from, e.g. "case.txt:7" (named in placement errors); not compared
    source: str | None = field(default=None, compare=False)
    # a random drop keeps this x, y (no search for a low start, no pull into the drop area):
    # the objects ``random_training_specs(border_share=...)`` puts at the workspace border
    keep_xy: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"unknown object shape {self.shape!r}; choose one of "
                             f"{sorted(SHAPES)}")
        for name, value in (("color", self.color), ("position", self.position),
                            ("euler", self.euler)):
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"ObjectSpec.{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        if not all(0.0 <= c <= 1.0 for c in self.color):
            raise ValueError(f"ObjectSpec.color must lie in [0, 1] (RGB), got {self.color}")

    @property
    def info(self) -> ShapeInfo:
        return SHAPES[self.shape]

    @property
    def rotation(self) -> np.ndarray:
        return euler_to_matrix(self.euler)

    @property
    def quat(self) -> np.ndarray:
        """MuJoCo quaternion (w, x, y, z) of the orientation."""
        return euler_to_quat(self.euler)

    @property
    def pose(self) -> np.ndarray:
        """4x4 pose of the object frame in the base frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T

    def with_pose(self, T: np.ndarray) -> ObjectSpec:
        """The same object at pose ``T`` (4x4)."""
        T = np.asarray(T, dtype=np.float64)
        return ObjectSpec(self.shape, self.color, tuple(T[:3, 3]), matrix_to_euler(T[:3, :3]),
                          self.source)


def random_color(rng: np.random.Generator) -> tuple[float, float, float]:
    """A palette colour (VPG's Tableau-10), chosen with ``rng``."""
    return PALETTE[int(rng.integers(len(PALETTE)))]


def random_euler(rng: np.random.Generator) -> tuple[float, float, float]:
    """A uniformly random orientation (uniform quaternion) as Euler angles."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return matrix_to_euler(R.reshape(3, 3))


def _check_shapes(shapes: Sequence[str], what: str) -> None:
    """Refuse an empty shape set or a shape the library lacks, naming it."""
    if not len(shapes):
        raise ValueError(f"{what} objects need at least one shape to draw from")
    for s in shapes:
        if s not in SHAPES:
            raise ValueError(f"unknown object shape {s!r}; choose from {sorted(SHAPES)}")


def random_training_specs(n: int, rng: np.random.Generator, workspace: Workspace | None = None,
                          *, shapes: Sequence[str] = TRAINING_SHAPES, margin: float = 0.10,
                          drop_height: float = 0.08, layer_height: float = 0.11,
                          resting: bool = False, border_share: float = 0.0,
                          border_band: float = 0.03) -> list[ObjectSpec]:
    """``n`` random objects above the workspace, ready to be dropped together.

    Shapes are drawn uniformly from ``shapes``, colours from the palette, orientations uniformly
    (``resting``, or a shape marked ``upright``: its resting pose, the identity, turned by a
    uniform yaw).
    As in VPG, x, y are uniform in the workspace shrunk by ``margin`` on every side. Objects are
    stacked in layers ``layer_height`` apart starting ``drop_height`` above the table; inside a
    layer the bounding spheres do not overlap, so nothing starts in penetration.
    ``border_share`` (a training option; 0 = VPG's drop): the last ``round(border_share * n)``
    objects start with their centre within ``border_band`` of the workspace edge instead (a side
    drawn uniformly, uniform along it and across the band) and keep that x, y in the drop
    (``ObjectSpec.keep_xy``), so clutter at the border, where evaluation loses objects, is seen.
    """
    if n < 0:
        raise ValueError(f"number of objects must be >= 0, got {n}")
    if not 0.0 <= border_share <= 1.0:
        raise ValueError(f"border_share must be in [0, 1] (the share of objects dropped at the "
                         f"workspace border), got {border_share}")
    if not 0.0 < border_band <= 0.1:
        raise ValueError(f"border_band must be in (0, 0.1] m (how far inside the workspace edge "
                         f"a border object's centre starts), got {border_band}")
    n_central = n - int(round(border_share * n))
    ws = workspace or Workspace()
    _check_shapes(shapes, "random")
    x_lo, x_hi = ws.x_min + margin, ws.x_max - margin
    y_lo, y_hi = ws.y_min + margin, ws.y_max - margin
    if x_hi <= x_lo or y_hi <= y_lo:
        raise ValueError(f"drop margin {margin} m leaves no room in workspace {ws}")
    specs: list[ObjectSpec] = []
    layer: list[tuple[float, float, float]] = []  # (x, y, radius) of the current layer
    z_layer = ws.z_table + drop_height
    for k in range(n):
        shape = shapes[int(rng.integers(len(shapes)))]
        r = SHAPES[shape].bounding_radius
        at_border = k >= n_central
        for _attempt in range(30):
            x, y = (_border_xy(rng, ws, border_band) if at_border
                    else (rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi)))
            if all((x - a) ** 2 + (y - b) ** 2 > (r + rb) ** 2 for a, b, rb in layer):
                break
        else:  # layer full: start the next one above
            z_layer += layer_height
            layer = []
        layer.append((x, y, r))
        upright = resting or SHAPES[shape].upright
        euler = (0.0, 0.0, float(rng.uniform(-math.pi, math.pi))) if upright else random_euler(rng)
        specs.append(ObjectSpec(shape, random_color(rng), (x, y, z_layer), euler,
                                keep_xy=at_border))
    return specs


# grid shapes (rows, columns) a packed cluster is drawn from, uniformly among those that fit
PACKED_GRIDS: tuple[tuple[int, int], ...] = ((1, 1), (1, 2), (2, 1), (2, 2), (1, 3), (3, 1),
                                             (2, 3), (3, 2), (3, 3))


def random_packed_specs(n: int, rng: np.random.Generator, workspace: Workspace | None = None,
                        *, shapes: Sequence[str] = TRAINING_SHAPES, gap: float = 0.002,
                        margin: float = 0.05, cluster_gap: float = 0.01,
                        max_side: float = 0.16, tries: int = 200) -> list[ObjectSpec]:
    """``n`` objects packed ``gap`` apart in clusters: a scene that calls for pushes.

    A training layout of this project (``scenario.layout=packed``; not VPG's drop, after which
    about a third of the blocks touch another). Each cluster is a grid of one shape, drawn
    uniformly from ``shapes``, at its resting pose (every block's identity pose), its cells
    the shape's footprint plus ``gap``; its ``(rows, columns)`` uniform among ``PACKED_GRIDS``
    that need at most the objects left and span at most ``max_side`` each way (a 1 x 1 cluster
    is an isolated object), turned by a uniform yaw and centred uniformly where its rectangle
    lies ``margin`` inside the workspace and ``cluster_gap`` from every earlier cluster's. The
    objects start 1 mm above the table at exact poses: the scene places them, it does not drop
    them. A cluster with no room in ``tries`` draws is drawn again one row or column smaller;
    a single object with no room starts a new layout, and 20 such layouts raise ``ValueError``
    (too many objects for the workspace)."""
    if n < 0:
        raise ValueError(f"number of objects must be >= 0, got {n}")
    if not 0.0 <= gap <= 0.02:
        raise ValueError(f"packed gap must be in [0, 0.02] m (between neighbours of a "
                         f"cluster), got {gap}")
    ws = workspace or Workspace()
    _check_shapes(shapes, "packed")
    for _layout in range(20):
        specs = _packed_layout(n, rng, ws, shapes, gap, margin, cluster_gap, max_side, tries)
        if specs is not None:
            return specs
    raise ValueError(f"no room for {n} packed objects in workspace {ws} (margin {margin} m) in "
                     f"20 layouts: ask for fewer objects")


def _packed_layout(n: int, rng: np.random.Generator, ws: Workspace, shapes: Sequence[str],
                   gap: float, margin: float, cluster_gap: float, max_side: float,
                   tries: int) -> list[ObjectSpec] | None:
    """One draw of ``random_packed_specs``; None where a single object finds no room."""
    specs: list[ObjectSpec] = []
    clusters: list[np.ndarray] = []  # corners (4, 2) of each cluster's rectangle
    while len(specs) < n:
        shape = SHAPES[shapes[int(rng.integers(len(shapes)))]]
        pitch = (2.0 * shape.half_extents[0] + gap, 2.0 * shape.half_extents[1] + gap)
        left = n - len(specs)
        grids = [g for g in PACKED_GRIDS if g[0] * g[1] <= left and
                 (g[0] == 1 or g[0] * pitch[0] <= max_side) and
                 (g[1] == 1 or g[1] * pitch[1] <= max_side)]
        rows, cols = grids[int(rng.integers(len(grids)))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        while True:
            half = (0.5 * rows * pitch[0], 0.5 * cols * pitch[1])
            corners = _free_cluster(rng, ws, half, yaw, margin, cluster_gap, clusters, tries)
            if corners is not None:
                break
            if rows == cols == 1:
                return None
            rows, cols = (rows - 1, cols) if rows >= cols else (rows, cols - 1)
        clusters.append(corners)
        centre = corners.mean(axis=0)
        c, s_ = math.cos(yaw), math.sin(yaw)
        z = ws.z_table + shape.half_extents[2] + 0.001
        for i in range(rows):
            for j in range(cols):
                u = (i - 0.5 * (rows - 1)) * pitch[0]
                v = (j - 0.5 * (cols - 1)) * pitch[1]
                xy = (float(centre[0] + c * u - s_ * v), float(centre[1] + s_ * u + c * v))
                specs.append(ObjectSpec(shape.name, random_color(rng), (*xy, z), (0.0, 0.0, yaw)))
    return specs


def _free_cluster(rng: np.random.Generator, ws: Workspace, half: tuple[float, float], yaw: float,
                  margin: float, cluster_gap: float, clusters: Sequence[np.ndarray],
                  tries: int) -> np.ndarray | None:
    """The corners of a rectangle of half sides ``half`` turned by ``yaw``, centred uniformly
    where it lies ``margin`` inside the workspace and ``cluster_gap`` from every rectangle of
    ``clusters`` (separating axes); None after ``tries`` draws."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-half[0], -half[1]], [half[0], -half[1]], [half[0], half[1]],
                      [-half[0], half[1]]])
    offsets = local @ np.array([[c, s], [-s, c]])
    ext = np.abs(offsets).max(axis=0)
    x_lo, x_hi = ws.x_min + margin + ext[0], ws.x_max - margin - ext[0]
    y_lo, y_hi = ws.y_min + margin + ext[1], ws.y_max - margin - ext[1]
    if x_hi < x_lo or y_hi < y_lo:
        return None
    for _ in range(tries):
        corners = offsets + (rng.uniform(x_lo, x_hi), rng.uniform(y_lo, y_hi))
        if all(_rectangles_apart(corners, other, cluster_gap) for other in clusters):
            return corners
    return None


def _rectangles_apart(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Whether two rectangles (corners (4, 2), in order) are at least ``gap`` apart along one
    of their four edge normals (the separating axis theorem)."""
    for rect in (a, b):
        for k in range(2):
            edge = rect[k + 1] - rect[k]
            normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb = a @ normal, b @ normal
            if pa.min() >= pb.max() + gap or pb.min() >= pa.max() + gap:
                return True
    return False


def _border_xy(rng: np.random.Generator, ws: Workspace, band: float) -> tuple[float, float]:
    """A point whose distance to the nearest workspace edge is uniform in [0, band]."""
    side = int(rng.integers(4))
    along = rng.uniform(0.0, 1.0)
    inset = rng.uniform(0.0, band)
    if side < 2:  # the x_min / x_max edge, anywhere along y
        x = ws.x_min + inset if side == 0 else ws.x_max - inset
        return x, ws.y_min + along * (ws.y_max - ws.y_min)
    y = ws.y_min + inset if side == 2 else ws.y_max - inset
    return ws.x_min + along * (ws.x_max - ws.x_min), y


# --------------------------------------------------------------------------------------------
# MuJoCo model building
# --------------------------------------------------------------------------------------------

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def add_object(body: mujoco.MjsBody, spec: ObjectSpec) -> None:
    """Add the geoms, mass, inertia and friction of ``spec.shape`` to ``body``.

    ``body`` is a free body the scene manager created (it adds the freejoint and sets the pose);
    this adds only geometry, named ``<body name>_<part>``. The object's mass is
    ``SHAPES[spec.shape].mass`` (uniform density over its geoms), its inertia computed by MuJoCo.
    """
    info = spec.info
    prefix = f"{body.name}_" if body.name else f"{info.name}_"
    density = info.mass / info.volume
    rgba = [*spec.color, 1.0]
    child = mujoco.MjSpec()
    frame = child.worldbody.add_frame()
    for k, part in enumerate(info.parts):
        kwargs = {}
        if part.kind == "mesh":
            mesh = child.add_mesh(name=f"mesh{k}")
            mesh.uservert = np.asarray(part.vertices, dtype=np.float64).ravel().tolist()
            mesh.userface = np.asarray(part.faces, dtype=np.int32).ravel().tolist()
            kwargs["meshname"] = f"mesh{k}"
        else:
            size = list(part.size) + [0.0] * (3 - len(part.size))
            kwargs["size"] = size
            kwargs["pos"] = list(part.pos)
            kwargs["quat"] = list(part.quat)
        frame.add_geom(
            name=f"{k}", type=_GEOM_TYPES[part.kind], density=density, rgba=rgba,
            friction=[info.friction, 0.005, info.rolling_friction or 0.0001],
            condim=info.condim, **kwargs,
        )
    body.attach_frame(frame, prefix=prefix)
