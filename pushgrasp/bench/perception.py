"""``pushgrasp-bench suite=perception``: heightmap and change-detection speed, one full simulated
calibration, and the measurements behind the perception defaults.

Targets: heightmaps from one 640 x 480 frame <= 10 ms; change detection <= 1 ms; a full
simulated calibration run <= 2 minutes (skipped with ``quick``).

``measure_fill_errors`` and ``measure_change_detection`` are the experiments that chose
``HeightmapConfig.fill`` and the ``ChangeConfig`` thresholds (their results are quoted in
``perception.change`` and ``perception.config``); run them with
``python -m pushgrasp.bench.perception fill|change [n] [noise_m] [seed]``.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time

import numpy as np

from pushgrasp.bench.measurement import Measurement, at_most, seconds_per_call
from pushgrasp.hal.interfaces import CameraIntrinsics
from pushgrasp.perception.change import change_detected, changed_pixels, pdd
from pushgrasp.perception.config import ChangeConfig
from pushgrasp.perception.heightmap import FILL_MODES, heightmaps
from pushgrasp.perception.synthetic import Box, look_at, render_boxes
from pushgrasp.workspace import Workspace

SUITE = "perception"
MOVED_M = 0.01  # a push "moved" the scene if some object moved more than this ...
MOVED_DEG = 5.0  # ... or turned more than this


# --------------------------------------------------------------------------------------------
# Simulator truth
# --------------------------------------------------------------------------------------------


def sim_true_heights(world, workspace: Workspace | None = None) -> np.ndarray:
    """(rows, cols) height above the table at every cell centre, by a vertical ray down from
    1 m in the simulator (exact geometry at the objects' current poses). Cells whose ray first
    hits something other than an object or the table (the robot) are NaN."""
    import mujoco

    from pushgrasp.hal.sim.model import OBJECT_BODY_PREFIX, TABLE_GEOM

    ws = workspace or world.workspace
    world.sync()
    m, d = world.model, world.data
    rows, cols = ws.shape
    top = ws.z_table + 1.0
    table_id = m.geom(TABLE_GEOM).id
    is_object = np.array([m.body(m.geom_bodyid[g]).name.startswith(OBJECT_BODY_PREFIX)
                          for g in range(m.ngeom)])
    out = np.full((rows, cols), np.nan)
    geomid = np.zeros(1, dtype=np.int32)
    down = np.array([0.0, 0.0, -1.0])
    pnt = np.zeros(3)
    for r in range(rows):
        pnt[1] = ws.y_min + (r + 0.5) * ws.resolution
        for c in range(cols):
            pnt[0] = ws.x_min + (c + 0.5) * ws.resolution
            pnt[2] = top
            dist = mujoco.mj_ray(m, d, pnt, down, None, True, -1, geomid)
            g = int(geomid[0])
            if g == table_id:
                out[r, c] = 0.0
            elif g >= 0 and is_object[g]:
                out[r, c] = max(top - dist - ws.z_table, 0.0)
    return out


def flat_top_mask(truth: np.ndarray, min_height: float = 0.005, flat: float = 0.001) -> np.ndarray:
    """Cells on an object top: above ``min_height`` and with every 5 x 5 neighbour within
    ``flat`` of them (no edges, no slopes)."""
    import cv2

    t = np.nan_to_num(truth, nan=-1.0).astype(np.float32)
    k = np.ones((5, 5), np.uint8)
    hi, lo = cv2.dilate(t, k), cv2.erode(t, k)
    return (t > min_height) & (hi - lo <= flat)


# --------------------------------------------------------------------------------------------
# Experiments
# --------------------------------------------------------------------------------------------


def _sim_world(seed: int, noise: float = 0.0):
    from pushgrasp.hal.sim.config import SimConfig
    from pushgrasp.hal.sim.world import SimWorld

    cfg = SimConfig()
    cfg.camera.depth_noise_std = float(noise)
    world = SimWorld(cfg, seed=seed)
    for dev in (world.arm, world.gripper, world.camera):
        dev.connect()
    return world


def measure_fill_errors(n_scenes: int = 10, seed: int = 0, noise: float = 0.001) -> dict:
    """Per fill mode: mean |error| (m) over the holes, and the fraction of hole cells more than
    5 mm off, against ``sim_true_heights`` on scenes of 4-10 dropped training blocks."""
    world = _sim_world(seed, noise)
    rng = np.random.default_rng(seed)
    errs: dict[str, list[np.ndarray]] = {m: [] for m in FILL_MODES}
    n_holes = n_cells = 0
    for _ in range(n_scenes):
        world.scene.reset(int(rng.integers(4, 11)))
        truth = sim_true_heights(world)
        frame = world.camera.read()
        for mode in FILL_MODES:
            hm = heightmaps(frame, world.workspace, fill=mode)
            holes = ~hm.valid & np.isfinite(truth)
            errs[mode].append(np.abs(hm.height[holes] - truth[holes]))
        n_holes += int(holes.sum())
        n_cells += holes.size
    out: dict[str, float | dict[str, float]] = {"hole_fraction": n_holes / n_cells}
    for mode, e in errs.items():
        e = np.concatenate(e) if e else np.zeros(0)
        out[mode] = {"mean_abs_m": float(e.mean()) if e.size else 0.0,
                     "frac_over_5mm": float((e > 0.005).mean()) if e.size else 0.0}
    return out


def _free_corridor(height: np.ndarray, ws: Workspace, x: float, y: float, theta: float,
                   length: float, clearance: float) -> bool:
    """True if nothing higher than 5 mm lies within ``clearance`` of the push segment."""
    rows, cols = height.shape
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    px = ws.x_min + (cc + 0.5) * ws.resolution - x
    py = ws.y_min + (rr + 0.5) * ws.resolution - y
    c, s = math.cos(theta), math.sin(theta)
    along = np.clip(px * c + py * s, 0.0, length)
    dist = np.hypot(px - along * c, py - along * s)
    return not np.any((dist < clearance) & (height > 0.005))


def _push_start(kind: str, world, rng: np.random.Generator, before: dict[str, np.ndarray],
                height: np.ndarray) -> tuple[float, float, float] | None:
    """(x, y, theta) of a scripted push of ``kind`` ("block": behind a block's centre, "empty":
    along a free corridor) inside the workspace, or None if 200 draws find none."""
    ws = world.workspace
    for _ in range(200):
        theta = float(rng.uniform(0, 2 * math.pi))
        if kind == "block":
            names = world.scene.in_workspace()
            if not names:
                return None
            cx, cy = before[names[int(rng.integers(len(names)))]][:2, 3]
            back, side = rng.uniform(0.05, 0.10), rng.uniform(-0.04, 0.04)
            c, s = math.cos(theta), math.sin(theta)
            x, y = cx - back * c - side * s, cy - back * s + side * c
        else:
            x, y = rng.uniform([ws.x_min + 0.05, ws.y_min + 0.05],
                               [ws.x_max - 0.05, ws.y_max - 0.05])
            if not _free_corridor(height, ws, x, y, theta, 0.10, 0.08):
                continue
        if ws.contains(x, y, 0.01):
            return float(x), float(y), theta
    return None


def measure_change_detection(n_trials: int = 60, seed: int = 0, noise: float = 0.001) -> dict:
    """Scripted pushes with depth noise on: a third aimed at a block (starting 5-10 cm behind its
    centre, up to 4 cm off its axis, so some only graze it), a third into free space, a third no
    push at all (two captures of a still scene). Each trial is labelled by the
    simulator's object poses (moved: some object moved > 1 cm or turned > 5 deg; unchanged:
    every object < 1 mm and < 0.5 deg; otherwise ambiguous, left out) and scored by PDD (with
    several dead bands) and by the pixel count."""
    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.control.primitives import push
    from pushgrasp.hal.interfaces import HardwareError, OutOfWorkspace

    world = _sim_world(seed, noise)
    ws = world.workspace
    rng = np.random.default_rng(seed + 1)
    pcfg = PrimitiveConfig()
    rows: list[dict] = []
    for trial in range(n_trials):
        kind = ("block", "empty", "still")[trial % 3]
        world.scene.reset(int(rng.integers(1, 7)))
        before = world.scene.object_poses()
        h0 = heightmaps(world.camera.read(), ws)
        if kind != "still":
            start = _push_start(kind, world, rng, before, h0.height)
            if start is None:
                continue
            x, y, theta = start
            r, c = ws.xy_to_pixel(x, y)
            window = h0.height[max(r - 5, 0): r + 6, max(c - 5, 0): c + 6]
            z = ws.z_table + float(window.max()) if window.size else ws.z_table
            try:
                push(world.arm, world.gripper, x, y, z, theta, ws, pcfg)
            except OutOfWorkspace:
                continue
            except HardwareError:  # blocked (pushed into a stack): not a scripted outcome
                world.reset_robot()
                continue
            world.step(50)  # let a pushed block come to rest
        else:
            world.step(200)
        after = world.scene.object_poses()
        h1 = heightmaps(world.camera.read(), ws)
        moved = 0.0
        turned = 0.0
        for name, T0 in before.items():
            T1 = after.get(name)
            if T1 is None:
                moved = math.inf
                continue
            moved = max(moved, float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])))
            cosang = (np.trace(T0[:3, :3].T @ T1[:3, :3]) - 1) / 2
            turned = max(turned, math.degrees(math.acos(float(np.clip(cosang, -1, 1)))))
        label = ("moved" if moved > MOVED_M or turned > MOVED_DEG else
                 "unchanged" if moved < 0.001 and turned < 0.5 else "ambiguous")
        rows.append({
            "kind": kind, "label": label, "moved_m": moved, "turned_deg": turned,
            "pdd": pdd(h0, h1), "pdd_db2": pdd(h0, h1, 0.002), "pdd_db5": pdd(h0, h1, 0.005),
            "pdd_db10": pdd(h0, h1, 0.010), "count": changed_pixels(h0, h1),
        })
    return {"noise": noise, "trials": rows, "summary": summarize_change(rows)}


def summarize_change(rows: list[dict], cfg: ChangeConfig | None = None) -> dict:
    """Per score: the largest value among unchanged trials and the smallest among moved ones,
    and false-positive / false-negative rates of the configured thresholds."""
    cfg = cfg or ChangeConfig()
    still = [r for r in rows if r["label"] == "unchanged"]
    moved = [r for r in rows if r["label"] == "moved"]
    out: dict = {"n_unchanged": len(still), "n_moved": len(moved),
                 "n_ambiguous": sum(r["label"] == "ambiguous" for r in rows)}
    for key in ("pdd", "pdd_db2", "pdd_db5", "pdd_db10", "count"):
        out[key] = {"max_unchanged": max((r[key] for r in still), default=float("nan")),
                    "min_moved": min((r[key] for r in moved), default=float("nan"))}
    db_key = {0.0: "pdd", 0.002: "pdd_db2", 0.005: "pdd_db5", 0.01: "pdd_db10"}.get(
        round(cfg.pdd_deadband, 3))
    if db_key is not None:
        out["fp_pdd"] = sum(r[db_key] > cfg.pdd_threshold for r in still) / max(len(still), 1)
        out["fn_pdd"] = sum(r[db_key] <= cfg.pdd_threshold for r in moved) / max(len(moved), 1)
    out["fp_count"] = sum(r["count"] > cfg.pixel_count_threshold for r in still) / max(
        len(still), 1)
    out["fn_count"] = sum(r["count"] <= cfg.pixel_count_threshold for r in moved) / max(
        len(moved), 1)
    return out


# --------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------


def _synthetic_frame():
    K = CameraIntrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
    T = look_at((-0.55, 0.0, 0.80), (-0.5, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    rng = np.random.default_rng(0)
    boxes = [Box((float(rng.uniform(-0.68, -0.32)), float(rng.uniform(-0.18, 0.18)), 0.025),
                 (0.05, 0.05, 0.05), float(rng.uniform(0, np.pi))) for _ in range(10)]
    return render_boxes(K, T, boxes, depth_noise=0.001, rng=rng)


def _calibration_seconds() -> float:
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from pushgrasp.apps import calibrate as app

    out = os.path.join(tempfile.mkdtemp(prefix="pushgrasp_bench_"), "camera_pose.json")
    if GlobalHydra.instance().is_initialized():  # inside pushgrasp-bench: same config search path
        cfg = compose("calibrate", overrides=[f"output={out}"])
    else:
        with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
            cfg = compose("calibrate", overrides=[f"output={out}"])
    t0 = time.perf_counter()
    app.run_calibration(app.calibrate_config(cfg), log=lambda *_: None)
    return time.perf_counter() - t0


def run(quick: bool = False) -> list[Measurement]:
    frame = _synthetic_frame()
    ws = Workspace()
    repeat = 10 if quick else 50
    rows = []
    for mode in ("zero", "border_min"):
        sec = seconds_per_call(lambda m=mode: heightmaps(frame, ws, fill=m), repeat=repeat)
        rows.append(at_most(SUITE, f"heightmaps 640x480 -> 224x224 (fill={mode})", sec * 1e3,
                            "ms", 10.0, "synthetic frame, 10 boxes, 1 mm noise"))
    h0 = heightmaps(frame, ws)
    h1 = heightmaps(_synthetic_frame(), ws)
    cfg = ChangeConfig(method="either")
    sec = seconds_per_call(lambda: change_detected(h0, h1, cfg), repeat=repeat * 10)
    rows.append(at_most(SUITE, "change detection (PDD + pixel count)", sec * 1e3, "ms", 1.0))
    if not quick:
        os.environ.setdefault("MUJOCO_GL", "egl")
        rows.append(at_most(SUITE, "full simulated calibration (27 poses)",
                            _calibration_seconds(), "s", 120.0))
    return rows


if __name__ == "__main__":  # the measurements behind the defaults
    import json

    what = sys.argv[1] if len(sys.argv) > 1 else "change"
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 60
    noise = float(sys.argv[3]) if len(sys.argv) > 3 else 0.001
    seed = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    os.environ.setdefault("MUJOCO_GL", "egl")
    if what == "fill":
        print(json.dumps(measure_fill_errors(n, seed=seed, noise=noise), indent=2))
    else:
        result = measure_change_detection(n, seed=seed, noise=noise)
        for r in result["trials"]:
            print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
        print(json.dumps(result["summary"], indent=2))
