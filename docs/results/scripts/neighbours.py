"""The distance from each object of a simulated scene to its nearest neighbour (MuJoCo geom
distances), shared by the measurement scripts beside it."""
import mujoco
import numpy as np


def nearest_distances(scene, cutoff: float = 0.01) -> dict[str, float]:
    """Name -> distance (m) from each live object to the nearest other one. ``mj_geomDistance``
    searches no farther than ``cutoff`` and returns ``cutoff`` beyond it, so an object with no
    neighbour that close gets ``cutoff`` (``inf`` only when it is the scene's one object)."""
    m, d = scene.world.model, scene.world.data
    owner = {g: o.name for o in scene.live_objects()
             for g in range(m.body_geomadr[o.body_id],
                            m.body_geomadr[o.body_id] + m.body_geomnum[o.body_id])}
    nearest = {o.name: np.inf for o in scene.live_objects()}
    fromto = np.zeros(6)
    geoms = list(owner)
    for i, g in enumerate(geoms):
        for h in geoms[i + 1:]:
            a, b = owner[g], owner[h]
            if a != b:
                dist = mujoco.mj_geomDistance(m, d, g, h, cutoff, fromto)
                nearest[a], nearest[b] = min(nearest[a], dist), min(nearest[b], dist)
    return nearest
