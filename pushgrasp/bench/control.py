"""Benchmark of the primitives in the simulated cell (the project's targets, 2-core CPU).

* one grasp primitive including one RGB-D capture: <= 0.5 s wall;
* one push: <= 0.5 s wall;
* TCP tracking error during the push stroke: <= 1 mm (reported by the simulated arm).

Scenes: 10 seeded training blocks dropped (the training scenario); each grasp targets a block's
centre from above with the jaw along one of its faces, each push starts beside a block.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from pushgrasp.bench.measurement import Measurement, at_most
from pushgrasp.control import primitives
from pushgrasp.control.config import PrimitiveConfig


def _targets(world):
    """(x, y, top z, yaw) of every object in the workspace, highest first."""
    out = []
    for o in world.scene.live_objects():
        T = world.scene.object_poses()[o.name]
        yaw = math.atan2(T[1, 0], T[0, 0])
        top = world.scene._object_aabbs()[world.scene.objects.index(o)][1, 2]
        if world.workspace.contains(T[0, 3], T[1, 3], margin=0.03):
            out.append((T[0, 3], T[1, 3], float(top), yaw))
    return sorted(out, key=lambda t: -t[2])


def run(quick: bool = False) -> list[Measurement]:
    from pushgrasp.hal.sim.world import SimWorld

    world = SimWorld(seed=0)
    cfg = PrimitiveConfig()
    ws = world.workspace
    n = 3 if quick else 10
    grasp_wall, grasp_sim, push_wall, push_track, successes = [], [], [], [], 0
    for k in range(n):
        world.scene.reset(10, rng=np.random.default_rng(k))
        targets = _targets(world)
        if not targets:
            continue
        x, y, top, yaw = targets[0]
        t0, s0 = time.perf_counter(), world.data.time
        ok = primitives.grasp(world.arm, world.gripper, x, y, top, yaw, ws, cfg)
        world.camera.read()
        grasp_wall.append(time.perf_counter() - t0)
        grasp_sim.append(world.data.time - s0)
        successes += bool(ok)
        world.scene.remove_lifted()
        world.gripper.open()
        targets = _targets(world)
        if not targets:
            continue
        x, y, _, yaw = targets[-1]
        d = np.array([math.cos(yaw), math.sin(yaw)])
        start = np.array([x, y]) - 0.045 * d
        if not ws.contains(float(start[0]), float(start[1]), margin=0.01):
            continue
        # the arm reports every executed motion: approach, descent, stroke, retreat, home
        world.arm.tracking_history.clear()
        t0 = time.perf_counter()
        res = primitives.push(world.arm, world.gripper, float(start[0]), float(start[1]), 0.012,
                              yaw, ws, cfg)
        push_wall.append(time.perf_counter() - t0)
        strokes = list(world.arm.tracking_history)
        if not res.blocked and len(strokes) >= 3:
            push_track.append(strokes[2].max_tcp_error)
    note = f"{n} trials, 10 blocks, median"
    rows = [
        at_most("control", "grasp primitive + 1 RGB-D capture (wall)",
                statistics.median(grasp_wall), "s", 0.5, note),
        Measurement("control", "grasp primitive, simulated robot time",
                    statistics.median(grasp_sim), "s", note=note),
        Measurement("control", "grasp success, heuristic target (highest block)",
                    successes / n, "", note=f"{successes}/{n}; jaw along the block's x axis"),
    ]
    if push_wall:
        rows.append(at_most("control", "push primitive (wall)", statistics.median(push_wall),
                            "s", 0.5, f"{len(push_wall)} pushes, median"))
    if push_track:
        rows.append(at_most("control", "TCP tracking error during the push stroke (max)",
                            1000 * max(push_track), "mm", 1.0, f"{len(push_track)} pushes"))
    return rows


if __name__ == "__main__":
    from pushgrasp.bench.measurement import format_table

    print(format_table(run(quick=False)))
