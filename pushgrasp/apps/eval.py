"""``pushgrasp-eval``: the paper's evaluation protocol (section 3.4.7) for a trained checkpoint.

    pushgrasp-eval                                  # preset=recommended, the shipped policy
    pushgrasp-eval preset=paper                     # the paper's primitives, selection, protocol
    pushgrasp-eval checkpoint=runs/train/<run>                  # every scenario, 30 runs each
    pushgrasp-eval checkpoint=<ckpt.pt> scenarios=[challenging/00,novel/02] runs=5
    pushgrasp-eval checkpoint=<ckpt.pt> scenario=file scenario.testcase=my_case.txt video=true
    pushgrasp-eval checkpoint=<ckpt.pt> workers=8 ray.address=auto     # runs spread over Ray
    pushgrasp-eval checkpoint=<ckpt.pt> scenario=vpg scenario.testcase_dir=<dir>  # VPG's 11 cases

A preset (``conf/preset``: ``recommended``, the default, or ``paper``) names the evaluation's
primitives, selection rules, heightmap view and protocol; the first printed line and the report
header name it and every override given against it.

For each scenario, ``runs`` runs (VPG: 30) start from the scenario's arrangement (a test case, or
a fresh seeded drop of random blocks per run) and act greedily (exploration off) until the
clearance rule ends them (``learning.metrics.end_of_run``), or after ``max_actions``. With
``learn_online=true`` (default; VPG's test protocol, ``apps.policy.OnlineLearningPolicy``) the
policy learns from each action of a run and starts every run from the trained weights; with
``false`` it is frozen.
A push succeeds when the heightmaps before and after differ (``perception.change``, eq. 45).

Writes into the output directory: ``episodes.jsonl`` (one row per action, the log the metrics are
computed from), ``report.md`` (Tables 2-4 layout, with the metric definitions), ``report.json``,
``qmaps/*.png`` (Figs 11-12) and, with ``video=true``, ``video/<scenario>.mp4``.

Where the paper is silent: the simulation is deterministic, so the n runs of a test case would
all be the same; each run therefore perturbs the arrangement by a seeded jitter
(``testcase_jitter_position`` = 1 mm in x and y, ``testcase_jitter_yaw`` = 1 degree about the
vertical, small beside the 2 mm gaps of the packed cases; 0 turns it off). The model preset is
read from the checkpoint (its training config) unless ``model_from_checkpoint=false``; run ``k``
of a scenario uses seed ``(seed, k)`` for its drop or jitter, so reruns are reproducible; a run
cut by ``max_actions`` counts as not completed. The run rules (VPG's and the paper's) are
``learning.metrics``'s: an object a grasp lifted counts as removed wherever it lands; an object
pushed out of the workspace does not end the run, which goes on with the objects still inside,
but a run that lost one is never completed; objects a test case parks outside the workspace are
not loaded at all.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import json
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pushgrasp.apps.build import (
    build_workcell,
    build_world,
    expand_scenario,
    load_scenario,
    scenario_name,
)
from pushgrasp.apps.cli import exit_on_user_error, hydra_app
from pushgrasp.apps.config import (
    CONFIG_MODULE,
    PRESET_KEYS,
    EvalAppConfig,
    ScenarioConfig,
    backend_of,
    changed_leaves,
    eval_config,
    evaluation_settings_changed,
    plain,
    register,
    robot_changed,
    section,
)
from pushgrasp.apps.policy import Decision, Policy, greedy_policy
from pushgrasp.apps.report import (
    qmap_image,
    video_frame,
    write_mp4,
    write_png,
    write_report,
)
from pushgrasp.apps.tensorboard import EvaluationBoard, require_tensorboard
from pushgrasp.learning.metrics import Step, end_of_run, scenario_metrics, summarize_run
from pushgrasp.workcell import Workcell, view_geometry

register()


def find_run_config(checkpoint: str) -> str | None:
    """The ``config.yaml`` of the training run a checkpoint belongs to, if any."""
    d = checkpoint if os.path.isdir(checkpoint) else os.path.dirname(os.path.abspath(checkpoint))
    for _ in range(3):
        cand = os.path.join(d, "config.yaml")
        if os.path.isfile(cand):
            return cand
        d = os.path.dirname(d)
    return None


def primitives_changed(given: dict[str, Any]) -> dict[str, Any]:
    """The keys of ``primitives`` config ``given`` whose value differs from the defaults (the
    paper's primitives, ``control.config.PrimitiveConfig``): what a report must name to be
    reproduced."""
    from pushgrasp.control.config import PrimitiveConfig

    return changed_leaves(given, dataclasses.asdict(PrimitiveConfig()))


def recorded_training(checkpoint: str, provenance_key: str, config_key: str) -> Any:
    """What a checkpoint's training recorded: a policy file's sidecar ``provenance`` entry
    (written by ``pushgrasp-export``), or for a training checkpoint its run's ``config.yaml``
    key (resolved to plain values); None where neither says."""
    from pushgrasp.learning.policy_file import is_policy_file, sidecar

    if os.path.isfile(checkpoint) and is_policy_file(checkpoint):
        meta = sidecar(checkpoint)
        if not os.path.isfile(meta):
            return None
        with open(meta) as f:
            return json.load(f).get("provenance", {}).get(provenance_key)
    run_cfg = find_run_config(checkpoint)
    value = OmegaConf.select(OmegaConf.load(run_cfg), config_key) if run_cfg else None
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def training_primitives(checkpoint: str) -> dict[str, Any] | None:
    """The primitives a checkpoint was trained with, where recorded (``recorded_training``:
    ``provenance.primitives_during_training`` or the run's ``primitives``)."""
    return recorded_training(checkpoint, "primitives_during_training", "primitives")


def primitives_unlike_training(checkpoint: str, given: dict[str, Any]) -> dict[str, list]:
    """``{key: [trained with, evaluated with]}`` for the recorded training primitives of
    ``checkpoint`` that the evaluation's ``primitives`` config ``given`` changes."""
    trained = training_primitives(checkpoint) or {}
    return {k: [v, given[k]] for k, v in trained.items() if k in given and given[k] != v}


def safe_name(name: str) -> str:
    return name.replace("/", "_").replace(os.sep, "_")


class JsonlWriter:
    """Append rows to a JSONL file, flushed after every row (a crash keeps what was written)."""

    def __init__(self, path: str) -> None:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.path = path
        self._f = open(path, "w")

    def write(self, row: dict) -> None:
        self._f.write(json.dumps(row) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def run_episode(workcell: Workcell, policy: Policy, change_fn: Callable[[Any, Any, bool], bool],
                n_objects_hint: int, max_failures: int, max_actions: int,
                on_step: Callable[[dict, Any, Decision], None] | None = None
                ) -> tuple[list[dict], int]:
    """One run from the current (freshly reset) scene; returns (rows, number of objects)."""
    left0 = workcell.objects_left()
    n_objects = int(left0) if left0 is not None else int(n_objects_hint)
    if n_objects < 1:
        raise RuntimeError("the scenario left no object in the workspace after its reset; check "
                           "the test case (at least one object must lie inside the workspace)")
    # a workcell that cannot tell pushed-out objects apart (the real robot) reports None
    pushed_out = getattr(workcell, "objects_pushed_out", lambda: None)
    agent = getattr(policy, "agent", None)
    if agent is not None:  # the heightmaps' extent, and the selection rules over this cell
        from pushgrasp.learning.selection import selection_rules

        agent.set_view(*view_geometry(workcell))
        agent.set_rules(selection_rules(agent.cfg, agent.model_cfg.num_rotations, workcell))
    hm = workcell.observe()
    rows: list[dict] = []
    steps: list[Step] = []
    out_before = pushed_out()
    for k in range(max_actions):
        decision = policy(hm)
        out = workcell.execute(decision.action, hm)
        hm_next = workcell.observe()
        changed = bool(out.grasp_success) or change_fn(hm, hm_next, out.executed)
        a = out.action
        row = {"step": k, "n_objects": n_objects, "primitive": a.primitive,
               "rotation": int(a.rotation), "row": int(a.row), "col": int(a.col),
               "q_value": float(a.q_value), "position": [float(v) for v in out.position],
               "theta": float(out.theta), "executed": bool(out.executed),
               "grasp_success": bool(out.grasp_success), "change_detected": changed,
               "objects_left": workcell.objects_left(), "removed": int(out.removed),
               "pushed_out": pushed_out(), "reset": workcell.needs_reset(),
               "fault": out.fault, "seconds": float(out.seconds),
               "grasp_opening": out.grasp_opening}
        rows.append(row)
        steps.append(Step.from_row(row))
        if on_step is not None:
            on_step(row, hm, decision)
        if end_of_run(steps, n_objects, max_failures) is not None:
            break
        # this action moved an object out (agent.lost_object_reward prices it when learning)
        lost = out_before is not None and (row["pushed_out"] or 0) > out_before
        out_before = row["pushed_out"]
        note = getattr(policy, "note_outcome", None)
        if note is not None:  # the selection rules' memories (edge_first, no_change_skip)
            note(a, bool(out.executed), bool(out.grasp_success), changed)
        learn = getattr(policy, "learn", None)
        if learn is not None:  # VPG's test protocol: learn from the action, the run goes on
            learn(hm, a, bool(out.executed), bool(out.grasp_success), changed, hm_next,
                  object_lost=lost)
        hm = hm_next
    return rows, n_objects


def _change_fn(cfg: EvalAppConfig) -> Callable[[Any, Any, bool], bool]:
    """A push's success (eq. 45): an executed action after which the heightmaps differ."""
    from pushgrasp.perception.change import change_detected

    change_cfg = cfg.perception.change

    def change_fn(prev, cur, executed: bool) -> bool:
        return executed and bool(change_detected(prev, cur, change_cfg))

    return change_fn


@dataclass
class RunRecord:
    """One evaluation run: its log rows, object count, Q-map images and video frames (run 0)."""

    rows: list[dict]
    n_objects: int
    qmaps: list[tuple[str, np.ndarray]]  # (path relative to the output directory, RGB image)
    frames: list[np.ndarray]
    first_qmap: np.ndarray | None = None  # logger.qmap_images: the first decision's Q map


def start_run(cfg: EvalAppConfig, cell: Workcell, base_case: list | None,
              rng: np.random.Generator) -> None:
    """Reset ``cell`` to the start of a run drawn from ``rng``: the test case ``base_case``
    jittered (``testcase_jitter_*``), or a drop of random blocks (also the environment's
    ``reset``, ``pushgrasp.envs``)."""
    cell.rng = rng
    if base_case is not None:
        cell.testcase = jittered(base_case, cell.rng, float(cfg.testcase_jitter_position),
                                 float(cfg.testcase_jitter_yaw))
    cell.reset()


def evaluate_run(cfg: EvalAppConfig, cell: Workcell, base_case: list | None, sc: ScenarioConfig,
                 name: str,
                 run: int, policy: Policy, change_fn: Callable) -> RunRecord:
    """Run ``run`` of a scenario, from its seed ``(seed, run)`` alone: the same episode in any
    process, after any earlier run."""
    reset = getattr(policy, "reset", None)
    if reset is not None:  # no memory of the last run (online learning: its trained weights)
        reset()
    start_run(cfg, cell, base_case, np.random.default_rng([int(cfg.seed), run]))
    board_qmap = bool(cfg.logger.tensorboard and cfg.logger.qmap_images)
    record = board_qmap or run == 0 and (int(cfg.qmap_pngs) > 0 or bool(cfg.video))
    qmaps: list[tuple[str, np.ndarray]] = []
    frames: list[np.ndarray] = []
    first: list[np.ndarray] = []

    def on_step(row, hm, decision):
        if decision.grasp_q is None and decision.push_q is None:
            return
        img = qmap_image(hm.color, decision.push_q, decision.grasp_q, decision.action)
        if board_qmap and not first:
            first.append(img)
        if run != 0:
            return
        if len(qmaps) < int(cfg.qmap_pngs):
            qmaps.append((os.path.join("qmaps", f"{safe_name(name)}_run00_step"
                                       f"{row['step']:03d}_{row['primitive']}.png"), img))
        if cfg.video:
            frames.append(video_frame(cell.camera.read().color, img))

    rows, n_obj = run_episode(cell, policy, change_fn, int(sc.n_objects), int(cfg.max_failures),
                              int(cfg.max_actions), on_step if record else None)
    return RunRecord(rows, n_obj, qmaps, frames, first[0] if first else None)


class EvalRunner:
    """``(scenario index, run) -> RunRecord`` over a world of its own: the job of one Ray worker
    of ``workers=N`` (built once per worker, in the worker's process)."""

    def __init__(self, cfg: EvalAppConfig, scenarios: list[ScenarioConfig],
                 policy: Policy) -> None:
        self.cfg, self.scenarios, self.policy = cfg, scenarios, policy
        self.world = build_world(cfg.robot, int(cfg.seed))
        self.change_fn = _change_fn(cfg)
        self.cells: dict[int, tuple[Workcell, list | None]] = {}

    def __call__(self, item: tuple[int, int]) -> RunRecord:
        i, run = item
        sc = self.scenarios[i]
        if i not in self.cells:
            cell = build_workcell(self.cfg, sc, int(self.cfg.seed), world=self.world)
            cell.connect()
            self.cells[i] = (cell, list(cell.testcase) if cell.testcase is not None else None)
        cell, base_case = self.cells[i]
        return evaluate_run(self.cfg, cell, base_case, sc, scenario_name(sc), run, self.policy,
                            self.change_fn)


def _model_name(cfg: EvalAppConfig, policy: Policy) -> str:
    """The preset the policy's networks were built from (a policy file carries its own)."""
    agent = getattr(policy, "agent", None)
    if agent is not None and hasattr(agent, "model_cfg"):
        return str(agent.model_cfg.name)
    return str(cfg.model.name)


def evaluate(cfg: EvalAppConfig, policy: Policy, out_dir: str,
             preset: dict[str, Any] | None = None) -> dict[str, str]:
    """Run every scenario of ``cfg``, write the episode log and the report; return the paths.

    ``preset`` (``run_eval``'s: the preset's name, what it was chosen on, what it sets beside the
    paper's protocol and the overrides given against it) heads the report.

    ``workers=N > 0`` spreads the runs over N Ray workers (``pushgrasp.distributed``), each
    with its own world and a copy of ``policy``; the files written are the same.
    """
    if cfg.runs < 1 or cfg.max_actions < 1:
        raise ValueError(f"runs and max_actions must be >= 1, got runs={cfg.runs}, "
                         f"max_actions={cfg.max_actions}")
    if cfg.scenario is not None:
        scenarios = expand_scenario(cfg.scenario)
    else:
        scenarios = [s for n in cfg.scenarios for s in expand_scenario(load_scenario(str(n)))]
    runs = int(cfg.runs)
    primitives = plain(cfg.primitives)
    unlike = primitives_unlike_training(str(cfg.checkpoint), primitives) if cfg.checkpoint else {}
    if unlike:
        print("[eval] note: evaluated with primitives the policy was not trained with: "
              + ", ".join(f"{k}={now} (trained {was})" for k, (was, now) in unlike.items()))
    pool = world = None
    if int(cfg.workers) > 0:
        from pushgrasp.distributed.evaluation import WorkerPool

        pool = WorkerPool(functools.partial(EvalRunner, cfg, scenarios, policy),
                          int(cfg.workers), cfg.ray)
    else:
        world = build_world(cfg.robot, int(cfg.seed))  # one world for every scenario
    change_fn = _change_fn(cfg)
    board = EvaluationBoard(out_dir, checkpoint_iterations(str(cfg.checkpoint))
                            if cfg.checkpoint else None) if cfg.logger.tensorboard else None
    log = JsonlWriter(os.path.join(out_dir, "episodes.jsonl"))
    metrics, per_run, images = {}, {}, []
    cell = None
    try:
        for i, sc in enumerate(scenarios):
            name = scenario_name(sc)
            if pool is not None:
                records = pool.map([(i, run) for run in range(runs)])
            else:
                cell = build_workcell(cfg, sc, int(cfg.seed), world=world)
                cell.connect()  # idempotent: the scenarios share the devices
                base_case = list(cell.testcase) if cell.testcase is not None else None
                records = (evaluate_run(cfg, cell, base_case, sc, name, run, policy, change_fn)
                           for run in range(runs))
            results = _collect(cfg, records, name, out_dir, log, images, board)
            metrics[name] = scenario_metrics(results)
            if board is not None:
                board.scenario(name, metrics[name])
            per_run[name] = [dict(run=i, **r.as_dict()) for i, r in enumerate(results)]
    finally:
        log.close()
        if board is not None:
            board.close()
        if cell is not None:
            cell.disconnect()
        close = getattr(world, "close", None)  # robot=twin: the controller's threads, ports
        if callable(close):
            close()
        if pool is not None:
            pool.close()
    meta = {**({"preset": preset} if preset else {}),
            "checkpoint": os.path.abspath(str(cfg.checkpoint)),
            "training_iterations": checkpoint_iterations(str(cfg.checkpoint)),
            "fine_tuned_from": fine_tuned_from(str(cfg.checkpoint)),
            "robot": backend_of(cfg.robot), "robot_changed": robot_changed(cfg.robot),
            "model": _model_name(cfg, policy), "runs_per_scenario": int(cfg.runs),
            "learn_online": bool(cfg.learn_online), "seed": int(cfg.seed),
            "primitives_changed": primitives_changed(primitives),
            "settings_changed": evaluation_settings_changed(cfg),
            "primitives_unlike_training": unlike, "primitives": primitives,
            "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "episode_log": "episodes.jsonl", "qmaps": [os.path.relpath(p, out_dir) for p in images]}
    paths = write_report(out_dir, metrics, per_run, meta, int(cfg.max_failures),
                         int(cfg.max_actions))
    paths["episodes"] = log.path
    return paths


def _collect(cfg: EvalAppConfig, records: Iterable[RunRecord], name: str, out_dir: str,
             log: JsonlWriter, images: list[str], board: EvaluationBoard | None = None) -> list:
    """Log and summarise a scenario's runs in order; Q-map PNGs and the video come from run 0."""
    results, frames = [], []
    bar = _progress(cfg, int(cfg.runs), name)
    for run, rec in enumerate(records):
        for rel, img in rec.qmaps:
            images.append(write_png(os.path.join(out_dir, rel), img))
        frames.extend(rec.frames)
        for r in rec.rows:
            log.write({"scenario": name, "run": run, **r})
        res = summarize_run([Step.from_row(r) for r in rec.rows], rec.n_objects,
                            int(cfg.max_failures))
        results.append(res)
        if board is not None:
            board.run(name, run, res, rec.first_qmap)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(completed=sum(r.completed for r in results), actions=res.actions)
    if bar is not None:
        bar.close()
    if frames:
        write_mp4(os.path.join(out_dir, "video", f"{safe_name(name)}.mp4"), frames)
    return results


def jittered(specs: list, rng: np.random.Generator, position: float, yaw: float) -> list:
    """The test case with every object moved by U(-position, position) m in x and y and turned by
    U(-yaw, yaw) rad about the vertical: the variation between runs that a deterministic
    simulator does not have by itself."""
    if position <= 0 and yaw <= 0:
        return list(specs)
    out = []
    for s in specs:
        dx, dy = rng.uniform(-position, position, 2) if position > 0 else (0.0, 0.0)
        dyaw = float(rng.uniform(-yaw, yaw)) if yaw > 0 else 0.0
        x, y, z = s.position
        rx, ry, rz = s.euler
        out.append(dataclasses.replace(s, position=(x + float(dx), y + float(dy), z),
                                       euler=(rx, ry, rz + dyaw)))
    return out


def _progress(cfg: EvalAppConfig, total: int, name: str):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"eval {name}", unit="run", file=sys.stderr)


def with_shipped_policy(cfg: EvalAppConfig) -> EvalAppConfig:
    """``cfg`` with ``checkpoint`` set to the shipped policy when none was given, and to the
    packaged file when it names a shipped policy (``compact_seed0_border``) rather than a path
    that exists."""
    from pushgrasp.learning.policy_file import shipped_or_path, shipped_policy_path

    if cfg.checkpoint:
        given = str(cfg.checkpoint)
        path = shipped_or_path(given)
        if path == given:
            return cfg
        print(f"[eval] checkpoint={given}: the shipped policy {path}")
        return dataclasses.replace(cfg, checkpoint=path)

    path = shipped_policy_path()
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no checkpoint given and no shipped policy at {path}; give "
                                "checkpoint=<run dir, checkpoint.pt or policy file>")
    print(f"[eval] no checkpoint given: evaluating the shipped policy {path}")
    return dataclasses.replace(cfg, checkpoint=path)


def checkpoint_iterations(path: str) -> int | None:
    """Training iterations behind a checkpoint (``trainer.iteration`` of a training checkpoint,
    or a top-level ``iterations``/``iteration``), read memory-mapped so that the replay buffer
    is not loaded twice; None where the file does not say."""
    import torch

    from pushgrasp.apps.policy import checkpoint_file

    try:
        payload = torch.load(checkpoint_file(path), map_location="cpu", weights_only=True,
                             mmap=True)
    except Exception:  # the policy loader reports a bad checkpoint; this only costs the figure
        return None
    if not isinstance(payload, dict):
        return None
    for value in (payload.get("trainer", {}).get("iteration")
                  if isinstance(payload.get("trainer"), dict) else None,
                  payload.get("iterations"), payload.get("iteration")):
        if isinstance(value, int | float):
            return int(value)
    return None


def fine_tuned_from(path: str) -> dict[str, Any] | None:
    """What a fine-tuned checkpoint started from (``trainer.init_weights``, as
    ``recorded_training`` finds it) and that file's own training iterations (None where it is
    gone or does not say); None for a policy trained from random weights."""
    from pushgrasp.learning.policy_file import shipped_or_path, shipped_policies

    init = recorded_training(path, "init_weights", "trainer.init_weights")
    if not init:
        return None
    init = str(init)
    found = shipped_or_path(init)
    if not os.path.exists(found):  # a path into a source checkout: the packaged file it names
        found = shipped_policies().get(os.path.splitext(os.path.basename(init))[0], found)
    before = checkpoint_iterations(found) if os.path.exists(found) else None
    return {"init_weights": init, "init_iterations": before}


def merged_model_config(cfg: EvalAppConfig) -> EvalAppConfig:
    """``cfg`` with the model section of the checkpoint's training run, when asked and found."""
    if not cfg.model_from_checkpoint:
        return cfg
    run_cfg = find_run_config(str(cfg.checkpoint))
    if run_cfg is None:
        return cfg
    trained = OmegaConf.load(run_cfg)
    if "model" not in trained:
        return cfg
    model = OmegaConf.merge(OmegaConf.structured(cfg.model), trained.model)
    return dataclasses.replace(cfg, model=section(model, "model"))


def compose_preset(name: str) -> EvalAppConfig:
    """The eval config that ``preset=<name>`` alone composes (no other override), typed."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():  # inside a Hydra app (or a test's compose)
        return eval_config(compose("eval", overrides=[f"preset={name}"]))
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return eval_config(compose("eval", overrides=[f"preset={name}"]))


def _preset_leaves(cfg: EvalAppConfig) -> dict[str, Any]:
    return {f.name: plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
            if f.name in PRESET_KEYS}


def preset_overrides(cfg: EvalAppConfig) -> dict[str, Any]:
    """The keys the preset governs (``config.PRESET_KEYS``, dotted) that ``cfg`` sets otherwise
    than its preset alone does: the overrides a report must name beside the preset."""
    alone = compose_preset(str(cfg.preset.name))
    return changed_leaves(_preset_leaves(cfg), _preset_leaves(alone))


def preset_departures(name: str) -> dict[str, Any]:
    """What preset ``name`` sets otherwise than ``preset=paper`` (dotted keys): none for paper."""
    return changed_leaves(_preset_leaves(compose_preset(name)),
                          _preset_leaves(compose_preset("paper")))


def announce_preset(cfg: EvalAppConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Print the evaluation's first line: its preset, what that sets beside the paper's protocol,
    and the overrides given against it; return (departures, overrides)."""
    name = str(cfg.preset.name)
    departures, overrides = preset_departures(name), preset_overrides(cfg)
    sets = (", ".join(f"{k}={v}" for k, v in departures.items()) if departures
            else "the paper's primitives, selection and protocol")
    line = f"[eval] preset={name}: {sets} (chosen on: {cfg.preset.chosen_on})"
    if overrides:
        line += "; overridden: " + ", ".join(f"{k}={v}" for k, v in overrides.items())
    print(line, flush=True)
    return departures, overrides


def run_eval(composed: DictConfig, out_dir: str) -> dict[str, str]:
    """Load the checkpoint's policy and evaluate it; return the written paths. The entry of
    ``pushgrasp-eval``: the composed config is typed here, once (``config.eval_config``)."""
    cfg = eval_config(composed)
    if cfg.logger.tensorboard:  # a missing extra fails before anything is loaded
        require_tensorboard()
    departures, overrides = announce_preset(cfg)
    preset = {"name": str(cfg.preset.name), "chosen_on": str(cfg.preset.chosen_on),
              "departures": departures, "overrides": overrides}
    cfg = with_shipped_policy(cfg)
    cfg = merged_model_config(cfg)
    t0 = time.perf_counter()
    policy = greedy_policy(cfg)
    paths = evaluate(cfg, policy, out_dir, preset)
    print(f"[eval] {time.perf_counter() - t0:.0f} s; report: {os.path.abspath(paths['markdown'])}")
    return paths


@hydra_app("pushgrasp-eval", "eval")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out_dir = str(cfg.output_dir) if cfg.output_dir else HydraConfig.get().runtime.output_dir
    exit_on_user_error("pushgrasp-eval", run_eval, cfg, out_dir)


if __name__ == "__main__":
    main()
