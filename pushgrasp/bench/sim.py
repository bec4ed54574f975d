"""``pushgrasp-bench suite=sim``: the simulated cell's speed and tracking figures.

Targets (2-core CPU): one 640 x 480 RGB-D frame <= 40 ms; the simulation >= 5x real time
with 26 objects; one grasp primitive including one RGB-D capture <= 0.5 s wall; one push
<= 0.5 s wall; TCP tracking error during a push <= 1 mm. Also reported without a target: the
scene reset times, the model rebuild (compile) and renderer rebuild times behind the choice of
rebuilding the model per scene, and the physics speed with every object awake (sleeping off).

The real-time factor is measured where it matters: while the push primitive drives the arm
through a settled 26-object pile (simulated seconds / wall seconds, planning included).
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from pushgrasp.bench.measurement import Measurement, at_least, at_most, seconds_per_call
from pushgrasp.hal.sim import SimConfig, SimWorld
from pushgrasp.hal.sim.devices import make_renderer

SUITE = "sim"


def _object_targets(world: SimWorld) -> list[tuple[float, float, float, float]]:
    """(x, y, top z, yaw) of the objects over the workspace, in scene order."""
    boxes = world.scene.object_boxes()
    inside = set(world.scene.in_workspace())
    out = []
    for name, T in world.scene.object_poses().items():
        if name in inside:
            out.append((float(T[0, 3]), float(T[1, 3]), float(boxes[name][1][2]),
                        math.atan2(T[1, 0], T[0, 0])))
    return out


def _free(world: SimWorld, x: float, y: float, margin: float) -> bool:
    """No object's box comes within ``margin`` of (x, y) in the plane."""
    for lo, hi in world.scene.object_boxes().values():
        if lo[0] - margin < x < hi[0] + margin and lo[1] - margin < y < hi[1] + margin:
            return False
    return True


def _timed_reset(world: SimWorld, n: int, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        world.scene.reset(n)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _primitive_rows(world: SimWorld, repeat: int) -> list[Measurement]:
    try:
        from pushgrasp.control import primitives
        from pushgrasp.control.config import PrimitiveConfig
    except ImportError:
        return [Measurement(SUITE, "grasp / push primitives", float("nan"), "", "", None,
                            "pushgrasp.control.primitives not available")]
    from pushgrasp.hal.interfaces import HardwareError

    cfg = PrimitiveConfig()
    rows: list[Measurement] = []
    # grasps in a training scene (10 objects), each with one RGB-D capture first
    world.scene.reset(10)
    grasp_times, grasp_sim, successes = [], [], 0
    for x, y, z, yaw in _object_targets(world)[:repeat]:
        s0 = world.data.time
        t0 = time.perf_counter()
        world.camera.read()
        try:
            ok = primitives.grasp(world.arm, world.gripper, x, y, z, yaw + math.pi / 2,
                                  world.workspace, cfg)
        except HardwareError:
            ok = False
        grasp_times.append(time.perf_counter() - t0)
        grasp_sim.append(world.data.time - s0)
        successes += bool(ok)
        world.scene.remove_lifted()
        world.gripper.open()
    if grasp_times:
        rows.append(at_most(SUITE, "grasp primitive + one RGB-D capture (10 objects)",
                            statistics.median(grasp_times), "s", 0.5,
                            f"median of {len(grasp_times)}; {statistics.median(grasp_sim):.2f} s "
                            f"simulated; {successes} lifted"))
    # pushes through a dense pile (26 objects)
    world.scene.reset(26)
    push_times, sims, tcp_errors = [], [], []
    for x, y, _z, yaw in _object_targets(world):
        if len(push_times) >= repeat:
            break
        # push along one of the object's axes, from 7 cm before its centre, where the fingers
        # can descend to 1.5 cm above the table without landing on anything (VPG takes the
        # push height from the heightmap; here the free start stands in for that)
        for k in range(4):
            theta = yaw + k * math.pi / 2
            sx, sy = x - 0.07 * math.cos(theta), y - 0.07 * math.sin(theta)
            if world.workspace.contains(sx, sy, 0.01) and _free(world, sx, sy, 0.02):
                break
        else:
            continue
        world.arm.tracking_history.clear()
        s0 = world.data.time
        t0 = time.perf_counter()
        try:
            primitives.push(world.arm, world.gripper, sx, sy, 0.015, theta, world.workspace, cfg)
        except HardwareError:
            continue
        push_times.append(time.perf_counter() - t0)
        sims.append(world.data.time - s0)
        tcp_errors.append(max(r.max_tcp_error for r in world.arm.tracking_history))
        if world.scene.check_fault():
            world.scene.recover()
    if push_times:
        rows.append(at_most(SUITE, "push primitive (26 objects)", statistics.median(push_times),
                            "s", 0.5, f"median of {len(push_times)}; "
                            f"{statistics.median(sims):.2f} s simulated"))
        rows.append(at_least(SUITE, "sim real-time factor, 26 objects, arm pushing",
                             sum(sims) / sum(push_times), "x", 5.0,
                             "simulated / wall time over the pushes, planning included"))
        rows.append(at_most(SUITE, "TCP tracking error during a push (max of all its motions)",
                            1000 * max(tcp_errors), "mm", 1.0,
                            f"median {1000 * statistics.median(tcp_errors):.3f} mm over "
                            f"{len(tcp_errors)} pushes"))
    return rows


def run(quick: bool = False) -> list[Measurement]:
    """The ``sim`` suite."""
    repeat = 3 if quick else 8
    rows: list[Measurement] = []
    world = SimWorld(SimConfig(), seed=0)

    # scene resets and the model rebuild behind them
    rows.append(Measurement(SUITE, "scene reset, 10 objects (drop + settle)",
                            _timed_reset(world, 10, 2 if quick else 5), "s", note="median"))
    rows.append(Measurement(SUITE, "scene reset, 26 objects (drop + settle)",
                            _timed_reset(world, 26, 2 if quick else 5), "s", note="median"))
    spec = world.base_spec
    compile_s = seconds_per_call(lambda: spec.copy().compile(), repeat=repeat, warmup=1)
    rows.append(Measurement(SUITE, "model rebuild (MjSpec copy + compile, no objects)",
                            1000 * compile_s, "ms"))

    # one RGB-D frame of a 26-object scene
    world.camera.read()
    frame_s = seconds_per_call(world.camera.read, repeat=5 * repeat, warmup=2)
    rows.append(at_most(SUITE, "RGB-D frame 640x480 (26 objects)", 1000 * frame_s, "ms", 40.0))


    t0 = time.perf_counter()
    renderer = make_renderer(world.model, 480, 640)
    renderer_s = time.perf_counter() - t0
    renderer.close()
    rows.append(Measurement(SUITE, "offscreen renderer rebuild (after a model rebuild)",
                            1000 * renderer_s, "ms"))

    # raw physics with every island awake (the cost that sleeping avoids)
    cfg = SimConfig()
    cfg.physics.sleep = False
    awake = SimWorld(cfg, seed=0)
    awake.scene.reset(26)
    steps = 250 if quick else 1000
    t0 = time.perf_counter()
    awake.step(steps)
    wall = time.perf_counter() - t0
    rows.append(Measurement(SUITE, "sim real-time factor, 26 objects all awake, arm holding",
                            steps * awake.model.opt.timestep / wall, "x",
                            note="sleeping off: the worst case"))

    rows.extend(_primitive_rows(world, repeat))
    return rows


if __name__ == "__main__":  # python -m pushgrasp.bench.sim
    for row in run(quick=True):
        value = "nan" if not np.isfinite(row.value) else f"{row.value:.4g}"
        print(f"{row.name:<56} {value:>10} {row.unit:<3} {row.target:<10} {row.ok} {row.note}")
