"""MuJoCo model building for the object library: the geoms, mass and friction of a shape.

``add_object(body, spec)`` builds the geoms in a small child ``MjSpec`` and attaches them to the
free body the scene manager made (``MjsBody.attach_frame``), which copies any mesh assets into
the parent spec under the body's name as prefix, so no access to the parent ``MjSpec`` is needed.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pushgrasp.hal.sim.objects import ObjectSpec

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
