"""Evaluation reports: ``report.md`` (the paper's Tables 2-4), ``report.json``, Q-map PNGs, MP4.

* ``report.md``: one table per scenario family in the layout of the paper's Tables 2-4 (random
  arrangements, challenging well-ordered test cases, novel objects; any other scenario in a
  fourth table; the ``vpg/*`` cases of ``scenario=vpg`` in VPG's Table II layout), columns
  Completion / Grasp success / Grasp to push ratio as in the paper, plus action efficiency, runs
  and the paper's own figure for comparison, followed by the metric definitions (section 3.4.7,
  eqs 46-47).
* ``report.json``: the same numbers, the per-run counts they come from, and the run's metadata.
* Q-map PNGs (Figs 11-12): push and grasp Q values, maximum over the k rotations, as a jet
  heatmap blended over the colour heightmap, upscaled 2x, the chosen action circled in white
  with a line along its direction; beside each panel a colour bar labelled with the Q values of
  its top, middle and bottom; grey panel title with the primitive, the chosen rotation in
  degrees (gripper closing or push direction, index r of the networks' k =
  ``model.num_rotations`` at r x 360 / k degrees: 10 with the paper's 36) and its Q value.
  Each PNG is ``QMAP_SIZE`` = (height, width) = (480, 896) pixels.
* Optional MP4 of one run: one frame per action, the camera image beside the Q-map panel.

Every file is written atomically (tmp file + ``os.replace``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np

from pushgrasp.atomic import atomic_path
from pushgrasp.learning.metrics import ScenarioMetrics

PANEL = 448  # pixels per Q-map panel (224 x 224 heightmap upscaled 2x)
TITLE = 32  # pixels of the title strip
BAR = 72  # pixels of the colour bar beside each panel (gradient + Q labels)
QMAP_SIZE = (PANEL + TITLE, 2 * (PANEL + BAR))  # (height, width) of a Q-map PNG

# The paper's figures (completion, grasp success, grasp-to-push ratio; %), Tables 2-4.
PAPER = {
    "random26": (80.0, 50.5, 77.1),
    "challenging/00": (96.8, 84.7, 99.5),
    "challenging/01": (86.7, 61.4, 95.3),
    "challenging/02": (96.8, 75.1, 100.0),
    "novel/00": (74.1, 73.9, 93.9),
    "novel/01": (80.0, 65.4, 93.2),
    "novel/02": (100.0, 95.8, 100.0),
}

FAMILIES = [
    ("random", "Table 2. Simulation results for random arrangements of objects"),
    ("challenging", "Table 3. Evaluation metrics of well-ordered arrangements test cases"),
    ("novel", "Table 4. Simulation results for novel object arrangements"),
    ("other", "Other scenarios"),
]
VPG_TABLE = ("VPG's Table II layout: simulation results on VPG's hand-designed test cases "
             "(scenario=vpg)")

DEFINITIONS = """\
## Metric definitions (section 3.4.7)

A run starts from the scenario's arrangement and ends when no object is left inside the
workspace, when more than {max_failures} consecutive actions failed (the clearance rule), on a
simulator fault, or after {max_actions} actions. An action fails when it achieved nothing: a
grasp that did not hold an object, a push that caused no detected change (eq. 45), or a target
the robot refused. An object that a grasp lifted counts as removed wherever it lands. An object
that a push or a collision moved out of the workspace does not end the run (it goes on with the
objects still inside), but the run no longer counts as completed. Objects that a test case parks
outside the workspace are not loaded. Exploration is off. With "learn online" (VPG's test
protocol) the policy takes one SGD step on each action it executes and starts every run from the
trained weights; without it the policy is frozen.

- **Completion** (average percent clearance): the percentage of the n runs that removed every
  object by grasping, without failing more than {max_failures} times in a row. Beside it, Wilson's
  95 % interval for the policy's true rate, the runs counted as independent trials: with 30
  runs a measured 86.7 % is consistent with 70.3-94.7 %, so two configurations 10 points apart
  on one 30-run cell are not told apart.
- **Grasp success** (eq. 46): N_successful_grasp / N_grasp_attempts * 100 %, computed per run and
  averaged over the runs that attempted a grasp (pooled over all runs in report.json).
- **Grasp to push ratio** (eq. 47, as VPG's `evaluate.py` computes it): grasp attempts / all
  actions * 100 %, per completed run, averaged; "n/a" where no run completed. Eq. 47 as printed
  (successful grasps / successful pushes) exceeds 100 % for any policy that grasps more than it
  pushes, while every ratio in the paper's tables is at most 100 % (100 % for a policy that
  never pushes), which VPG's definition reproduces; the printed form is in report.json as
  `grasp_per_push_success`, the share over every run as `grasp_to_push_ratio_all_runs`.
- **Action efficiency** (VPG): objects removed / actions taken * 100 %, per run, averaged.
"""


def family(scenario: str) -> str:
    """The table a scenario belongs in: random, challenging, novel, vpg or other."""
    if scenario.startswith("vpg/"):
        return "vpg"
    if scenario.startswith("random") or scenario == "train":
        return "random"
    for fam in ("challenging", "novel"):
        if scenario.startswith(fam):
            return fam
    return "other"


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.1f} %"


def _interval(m: ScenarioMetrics) -> str:
    if m.completion_low is None or m.completion_high is None:
        return "-"
    return f"{m.completion_low:.1f}-{m.completion_high:.1f} %"


def _fine_tuning(meta: Mapping[str, Any], iterations: int | None) -> str:
    """``, fine-tuned from X after its N (M in all)`` for a fine-tuned policy, else ``""``."""
    ft = meta.get("fine_tuned_from")
    if not ft:
        return ""
    before = ft.get("init_iterations")
    text = f", fine-tuned from `{ft['init_weights']}`"
    if before is None:
        return text + " (its own iterations unknown)"
    text += f" after its {int(before):,}"
    return text + (f" ({int(before) + int(iterations):,} in all)" if iterations is not None else "")


def markdown_report(metrics: Mapping[str, ScenarioMetrics], meta: Mapping[str, Any],
                    max_failures: int = 10, max_actions: int | None = None) -> str:
    """The text of ``report.md``."""
    lines = ["# pushgrasp evaluation report", "", *preset_lines(meta.get("preset"))]
    for key in ("checkpoint", "training_iterations", "robot", "model", "runs_per_scenario",
                "learn_online", "seed", "date"):
        if key in meta:
            value = meta[key]
            if key == "training_iterations":
                value = "unknown (the checkpoint does not say)" if value is None else \
                    f"{int(value):,} training iterations"
                lines.append(f"- trained for: {value}{_fine_tuning(meta, meta[key])}")
                continue
            if key == "robot" and meta.get("robot_changed"):
                changed = ", ".join(f"`{k}={v}`" for k, v in meta["robot_changed"].items())
                lines.append(f"- robot: `{value}` with {changed} (the rest `robot={value}`'s)")
                continue
            lines.append(f"- {key.replace('_', ' ')}: `{value}`")
    if "primitives_changed" in meta:
        changed = meta["primitives_changed"]
        lines.append("- primitives: " + (", ".join(f"`{k}={v}`" for k, v in changed.items())
                                         + " (the rest the defaults)" if changed
                                         else "the defaults (the paper's)"))
    if meta.get("settings_changed"):
        lines.append("- also set: " + ", ".join(f"`{k}={v}`"
                                               for k, v in meta["settings_changed"].items()))
    lines.append("")
    for fam, title in FAMILIES:
        names = [n for n in metrics if family(n) == fam]
        if not names:
            continue
        lines += [f"## {title}", "",
                  "| Test-cases | Completion | Grasp success | Grasp to push ratio "
                  "| Action efficiency | Runs | Paper (completion / grasp / ratio) "
                  "| Completion, 95 % interval |",
                  "|---|---|---|---|---|---|---|---|"]
        for n in names:
            m = metrics[n]
            paper = PAPER.get(n)
            ref = " / ".join(f"{v:.1f} %" for v in paper) if paper else "-"
            lines.append(f"| {n} | {_pct(m.completion)} | {_pct(m.grasp_success)} | "
                         f"{_pct(m.grasp_to_push_ratio)} | {_pct(m.action_efficiency)} | "
                         f"{m.runs} | {ref} | {_interval(m)} |")
        lines.append("")
    lines += vpg_table(metrics)
    lines.append(DEFINITIONS.format(max_failures=max_failures,
                                    max_actions=max_actions if max_actions else "no limit of"))
    return "\n".join(lines)


def preset_lines(preset: Mapping[str, Any] | None) -> list[str]:
    """The header lines naming the evaluation's preset and any override given against it."""
    if not preset:
        return []
    sets = preset.get("departures") or {}
    what = (", ".join(f"`{k}={v}`" for k, v in sets.items()) if sets
            else "the paper's primitives, selection and protocol")
    lines = [f"- preset: `{preset['name']}` ({what}; chosen on: {preset.get('chosen_on', '')})"]
    if preset.get("overrides"):
        lines.append("- overriding the preset: "
                     + ", ".join(f"`{k}={v}`" for k, v in preset["overrides"].items()))
    return lines


def vpg_table(metrics: Mapping[str, ScenarioMetrics]) -> list[str]:
    """Lines of the VPG Table II layout for the ``vpg/*`` scenarios (one row per test case, then
    their mean), or none if there are none. VPG's columns: completion, grasp success, action
    efficiency; the mean of each is over the cases that have it."""
    names = [n for n in metrics if family(n) == "vpg"]
    if not names:
        return []
    lines = [f"## {VPG_TABLE}", "",
             "| Test case | Completion | Grasp success | Action efficiency | Runs |",
             "|---|---|---|---|---|"]
    for n in names:
        m = metrics[n]
        lines.append(f"| {n.removeprefix('vpg/')} | {_pct(m.completion)} | "
                     f"{_pct(m.grasp_success)} | {_pct(m.action_efficiency)} | {m.runs} |")

    def mean(attr: str) -> float | None:
        vals = [getattr(metrics[n], attr) for n in names if getattr(metrics[n], attr) is not None]
        return sum(vals) / len(vals) if vals else None

    lines += [f"| **Mean** ({len(names)} cases) | {_pct(mean('completion'))} | "
              f"{_pct(mean('grasp_success'))} | {_pct(mean('action_efficiency'))} | "
              f"{sum(metrics[n].runs for n in names)} |", ""]
    return lines


# ----------------------------------------------------------------------------------------------
# atomic writes
# ----------------------------------------------------------------------------------------------


def _atomic(path: str, write) -> str:
    with atomic_path(path) as tmp:
        write(tmp)
    return path


def write_text(path: str, text: str) -> str:
    def w(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    return _atomic(path, w)


def write_json(path: str, payload: Any) -> str:
    return write_text(path, json.dumps(payload, indent=2, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "as_dict"):
        return o.as_dict()
    raise TypeError(f"cannot write {type(o).__name__} to JSON")


def write_png(path: str, rgb: np.ndarray) -> str:
    def w(tmp):
        if not cv2.imwrite(tmp, cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write PNG {path}")

    return _atomic(path, w)


def write_report(out_dir: str, metrics: Mapping[str, ScenarioMetrics],
                 runs: Mapping[str, Sequence[Mapping]], meta: Mapping[str, Any],
                 max_failures: int = 10, max_actions: int | None = None) -> dict[str, str]:
    """Write ``report.md`` and ``report.json`` into ``out_dir``; return their paths."""
    md = write_text(os.path.join(out_dir, "report.md"),
                    markdown_report(metrics, meta, max_failures, max_actions))
    payload = {"meta": dict(meta), "max_consecutive_failures": max_failures,
               "max_actions_per_run": max_actions,
               "scenarios": {n: {"metrics": m.as_dict(), "paper": PAPER.get(n),
                                 "runs": list(runs.get(n, []))} for n, m in metrics.items()}}
    js = write_json(os.path.join(out_dir, "report.json"), payload)
    return {"markdown": md, "json": js}


# ----------------------------------------------------------------------------------------------
# Q-map images (Figs 11-12)
# ----------------------------------------------------------------------------------------------


def _panel(color: np.ndarray, q: np.ndarray, marked: tuple[int, int, float] | None,
           title: str) -> np.ndarray:
    """One panel: ``q`` (H, W) as a jet heatmap over ``color`` (H, W, 3), upscaled to PANEL."""
    q = np.nan_to_num(np.asarray(q, dtype=np.float64))
    lo, hi = float(q.min()), float(q.max())
    norm = np.zeros_like(q) if hi - lo < 1e-12 else (q - lo) / (hi - lo)
    heat = cv2.applyColorMap((norm * 255).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1]
    img = (0.5 * heat + 0.5 * color).astype(np.uint8)
    img = cv2.resize(img, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
    img = np.ascontiguousarray(img)
    if marked is not None:
        row, col, theta = marked
        sy, sx = PANEL / q.shape[0], PANEL / q.shape[1]
        c = (int(round((col + 0.5) * sx)), int(round((row + 0.5) * sy)))
        cv2.circle(img, c, 14, (255, 255, 255), 2, cv2.LINE_AA)
        tip = (int(round(c[0] + 28 * math.cos(theta))), int(round(c[1] + 28 * math.sin(theta))))
        cv2.line(img, c, tip, (255, 255, 255), 2, cv2.LINE_AA)
    img = np.concatenate([img, _colour_bar(lo, hi)], axis=1)
    strip = np.full((TITLE, PANEL + BAR, 3), 60, np.uint8)
    cv2.putText(strip, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                cv2.LINE_AA)
    return np.concatenate([strip, img], axis=0)


def _colour_bar(lo: float, hi: float) -> np.ndarray:
    """(PANEL, BAR, 3): the jet scale of a panel, ``hi`` at the top, ``lo`` at the bottom,
    labelled with the Q values at its top, middle and bottom."""
    bar = np.full((PANEL, BAR, 3), 255, np.uint8)
    ramp = np.linspace(255, 0, PANEL).astype(np.uint8)[:, None]
    jet = cv2.applyColorMap(ramp, cv2.COLORMAP_JET)[..., ::-1]  # (PANEL, 1, 3) RGB
    bar[:, 6:22] = jet
    for y, v in ((10, hi), (PANEL // 2, 0.5 * (lo + hi)), (PANEL - 4, lo)):
        cv2.putText(bar, f"{v:.3f}", (25, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return bar


def qmap_image(color: np.ndarray, push_q: np.ndarray | None, grasp_q: np.ndarray | None,
               action: Any | None) -> np.ndarray:
    """Push and grasp Q maps side by side (``QMAP_SIZE``), ``action`` marked on its map.

    ``push_q``, ``grasp_q``: (H, W) or (k, H, W) Q values, or None for a primitive without a
    network; with rotations, the maximum over rotations is shown. ``action``: a
    ``workcell.Action`` (or None).
    """
    maps = {}
    for name, q in (("push", push_q), ("grasp", grasp_q)):
        if q is None:  # e.g. the grasp-only ablation has no push network
            maps[name] = None
            continue
        q = np.asarray(q)
        q = q.max(axis=0) if q.ndim == 3 else q
        if q.shape != color.shape[:2]:
            raise ValueError(f"{name} Q map {q.shape} does not match the colour heightmap "
                             f"{color.shape[:2]}")
        maps[name] = q
    panels = []
    for name, q in maps.items():
        if q is None:
            panels.append(_panel(color, np.zeros(color.shape[:2]), None, f"{name}: no network"))
            continue
        mark = None
        title = f"{name} Q: max {float(np.max(q)):.3f}"
        if action is not None and action.primitive == name:
            mark = (action.row, action.col, action.theta)
            title += (f" | chosen {math.degrees(action.theta):.4g} deg (r={action.rotation}) "
                      f"Q={action.q_value:.3f}")
        panels.append(_panel(color, q, mark, title))
    return np.concatenate(panels, axis=1)


def write_qmap_png(path: str, color: np.ndarray, push_q: np.ndarray, grasp_q: np.ndarray,
                   action: Any | None) -> str:
    return write_png(path, qmap_image(color, push_q, grasp_q, action))


def write_mp4(path: str, frames: Sequence[np.ndarray], fps: float = 2.0) -> str | None:
    """Write RGB ``frames`` (all one size) as an MP4 (``mp4v``); None if there are none."""
    if not frames:
        return None
    h, w = frames[0].shape[:2]

    def wr(tmp):
        vw = cv2.VideoWriter(tmp, cv2.VideoWriter.fourcc(*"mp4v"), fps, (w, h))
        if not vw.isOpened():
            raise OSError(f"OpenCV cannot write MP4 video {path}")
        for f in frames:
            vw.write(cv2.cvtColor(np.ascontiguousarray(f), cv2.COLOR_RGB2BGR))
        vw.release()

    return _atomic(path, wr)


def video_frame(camera_rgb: np.ndarray, qmap_rgb: np.ndarray) -> np.ndarray:
    """The camera image scaled to the Q-map panel's height, beside it."""
    h = qmap_rgb.shape[0]
    scale = h / camera_rgb.shape[0]
    cam = cv2.resize(camera_rgb, (int(round(camera_rgb.shape[1] * scale)), h))
    return np.concatenate([cam, qmap_rgb], axis=1)
