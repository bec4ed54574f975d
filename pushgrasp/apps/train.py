"""``pushgrasp-train``: deep Q-learning of pushing and grasping (section 3.4.6).

    pushgrasp-train                                    # simulation, paper model, 3000 iterations
    pushgrasp-train model=light iterations=300         # the CPU preset
    pushgrasp-train resume=true                        # continue the latest run under runs/train
    pushgrasp-train resume=true run_dir=runs/train/<run> iterations=5000   # ... and train longer
    pushgrasp-train -m ablation=full,grasp_only,no_push_reward,sgd_no_momentum
    pushgrasp-train model=light trainer.actors=8 ray.address=auto   # Ape-X on a Ray cluster

A run directory (hydra's output directory, or ``run_dir``) holds ``config.yaml`` (the resolved
config: what the run did, and what ``pushgrasp-eval`` reads the model preset from), the
trainer's log and checkpoints, and ``learning_curves.png`` (Figs 14-15), refreshed every
``plot_every`` iterations and at the end. A tqdm bar shows the ETA and the running grasp
success, push success (share of pushes that changed the scene) and epsilon.

``resume=true`` continues a run with the config it saved: no override needs repeating. Only the
run-control keys (``RUN_CONTROL``: ``iterations``, ``progress``, ``plot_every``, ``plot_window``,
``verbose``) may be given anew; any other override that differs from the saved config is refused
with a message naming its keys, since the checkpoint was trained with the saved values.

A multirun puts each run in ``runs/multirun/<time>/<n>_<ablation>``; plot them together with
``pushgrasp-plot runs/multirun/<time>``.
"""

from __future__ import annotations

import copy
import glob
import os
import sys
import time
from collections import deque
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf

from pushgrasp.apps.cli import RENAMED_KEYS, hydra_app, renamed
from pushgrasp.apps.config import TrainAppConfig, flat_keys, register, train_config
from pushgrasp.apps.report import write_text
from pushgrasp.apps.tensorboard import add_training_row, require_tensorboard, training_board

if TYPE_CHECKING:
    from pushgrasp.learning.config import LearningConfig

register()

LEARNING_SECTIONS = ("model", "ablation", "agent", "replay", "trainer")
# keys a resumed run may take from the command line; every other key comes from its config.yaml
RUN_CONTROL = ("iterations", "progress", "plot_every", "plot_window", "verbose", "logger")


class RunningStats:
    """Grasp and push success over the last ``window`` attempts of each, and the last epsilon."""

    def __init__(self, window: int = 200) -> None:
        self.grasps: deque[bool] = deque(maxlen=window)
        self.pushes: deque[bool] = deque(maxlen=window)
        self.epsilon = float("nan")

    def add(self, row: dict) -> None:
        if row.get("primitive") == "grasp":
            self.grasps.append(bool(row.get("grasp_success")))
        elif row.get("primitive") == "push":
            self.pushes.append(bool(row.get("change_detected")))
        if row.get("epsilon") is not None:
            self.epsilon = float(row["epsilon"])

    @staticmethod
    def _rate(d: deque) -> float:
        return sum(d) / len(d) if d else float("nan")

    def rates(self) -> tuple[float, float]:
        """(grasp, push) success over the window (nan before the first attempt)."""
        return self._rate(self.grasps), self._rate(self.pushes)

    def postfix(self) -> dict[str, str]:
        return {"grasp": f"{self._rate(self.grasps):.2f}", "push": f"{self._rate(self.pushes):.2f}",
                "eps": f"{self.epsilon:.3f}"}


def latest_run(root: str = os.path.join("runs", "train")) -> str | None:
    """The most recently modified run directory under ``root`` that holds a checkpoint."""
    cands = [d for d in glob.glob(os.path.join(root, "*")) if os.path.isdir(d)
             and (glob.glob(os.path.join(d, "*.pt")) or glob.glob(os.path.join(d, "*", "*.pt")))]
    return max(cands, key=os.path.getmtime) if cands else None


def resolve_run_dir(run_dir: str | None, resume: bool, hydra_dir: str | None) -> str:
    """Where this run writes: ``run_dir``, the latest run on ``resume``, or hydra's directory."""
    if run_dir:
        return str(run_dir)
    if resume:
        found = latest_run()
        if found is None:
            raise FileNotFoundError("resume=true but no run with a checkpoint under runs/train; "
                                    "name one with run_dir=<path>")
        return found
    if hydra_dir is None:
        raise ValueError("train: set run_dir (no hydra output directory outside the app)")
    return hydra_dir


def learning_config(cfg: TrainAppConfig, run_dir: str) -> LearningConfig:
    """The learner's ``LearningConfig`` from the app config (validated), writing to ``run_dir``."""
    from pushgrasp.learning.config import LearningConfig

    trainer = copy.copy(cfg.trainer)
    trainer.run_dir = run_dir
    trainer.iterations = int(cfg.iterations)
    trainer.seed = int(cfg.seed)
    trainer.resume = bool(cfg.resume)
    lc = LearningConfig(model=cfg.model, ablation=cfg.ablation, agent=cfg.agent,
                        replay=cfg.replay, trainer=trainer)
    lc.validate()
    return lc


def given_keys(overrides: list[str]) -> list[str]:
    """The config keys (dotted) that command-line overrides set, groups included."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    keys = []
    for o in OverridesParser.create().parse_overrides(overrides):
        key = o.key_or_group.replace("/", ".")
        keys.append(o.package if o.package else key)
    return keys


def _saved_run_config(run_dir: str) -> DictConfig | None:
    """``run_dir/config.yaml`` typed by the train schema (its robot schema by its backend)."""
    from pushgrasp.apps.config import ROBOT_SCHEMAS, TrainAppConfig

    path = os.path.join(run_dir, "config.yaml")
    if not os.path.isfile(path):
        return None
    saved = OmegaConf.load(path)
    backend = str(OmegaConf.select(saved, "robot.backend", default="sim"))
    if backend not in ROBOT_SCHEMAS:
        raise ValueError(f"{path}: robot.backend={backend!r} is none of {sorted(ROBOT_SCHEMAS)}")
    schema = OmegaConf.structured(TrainAppConfig)
    schema.robot = OmegaConf.structured(ROBOT_SCHEMAS[backend])
    try:
        merged = OmegaConf.merge(schema, saved)
    except Exception as exc:
        key = getattr(exc, "full_key", None)
        if key in RENAMED_KEYS:
            raise ValueError(f"{path}: {renamed(key)}") from None
        raise ValueError(f"{path} does not fit this version of pushgrasp-train "
                         f"({' '.join(str(exc).split())})") from None
    if not isinstance(merged, DictConfig):
        raise ValueError(f"{path} must hold a mapping (a run's config), not a list")
    return merged


def _leaves(cfg: DictConfig, key: str) -> dict[str, object]:
    """Resolved leaf values under ``key`` (dotted paths), leaving out interpolated ones: a value
    derived from another key (``trainer.iterations: ${iterations}``) is checked at its source."""
    node = OmegaConf.select(cfg, key, default=None)
    if not OmegaConf.is_config(node):
        return {key: node.name if hasattr(node, "name") and not isinstance(node, str) else node}
    raw = flat_keys(OmegaConf.to_container(node, resolve=False, enum_to_str=True), key)
    resolved = flat_keys(OmegaConf.to_container(node, resolve=True, enum_to_str=True), key)
    return {p: v for p, v in resolved.items()
            if not (isinstance(raw.get(p), str) and str(raw[p]).startswith("${"))}


def _brief(cfg: DictConfig, key: str) -> str:
    """A config value in a few words: a section by its name, a value as written."""
    node = OmegaConf.select(cfg, key, default=None)
    if isinstance(node, DictConfig):
        for name in ("name", "backend"):
            if name in node:
                return str(node[name])
        return "{...}"
    return str(OmegaConf.to_container(node) if OmegaConf.is_config(node) else node)


def resumed_config(cfg: DictConfig, run_dir: str, overrides: list[str] | None) -> DictConfig:
    """The config a resumed run continues with: its saved ``config.yaml``, plus the
    ``RUN_CONTROL`` keys of ``overrides``. A given key that differs from the saved one is refused
    (``overrides=None``: every key of ``cfg`` counts as given)."""
    saved = _saved_run_config(run_dir)
    if saved is None:  # stopped before its first config was written: nothing to keep
        return cfg
    keys = given_keys(overrides) if overrides is not None else [str(k) for k in cfg.keys()]
    conflicts = []
    for key in keys:
        top = key.split(".")[0]
        if top in ("resume", "run_dir"):
            continue
        if top in RUN_CONTROL:
            OmegaConf.update(saved, key, OmegaConf.select(cfg, key), merge=False)
            continue
        given = OmegaConf.select(cfg, key, default=None)
        ran = OmegaConf.select(saved, key, default=None)
        ident = next((n for n in ("name", "backend") if isinstance(given, DictConfig)
                      and isinstance(ran, DictConfig) and n in given and n in ran), None)
        if overrides is not None and ident and given[ident] == ran[ident]:
            continue  # the same preset named again: the run keeps its saved values
        mine, theirs = _leaves(cfg, key), _leaves(saved, key)
        differ = [p for p in mine if theirs.get(p, mine[p]) != mine[p]]
        if differ:
            shown = key if ident else differ[0]
            conflicts.append(f"{shown} (the run: {_brief(saved, shown)}, given: "
                             f"{_brief(cfg, shown)})")
    if conflicts:
        raise ValueError(f"resume: {run_dir} was trained with other settings: "
                         f"{', '.join(conflicts)}; it continues with its saved config.yaml, so "
                         "drop these overrides (or start a new run without resume=true)")
    saved.resume = True
    saved.run_dir = run_dir
    return saved


def write_run_config(cfg: DictConfig, run_dir: str) -> str:
    """The resolved config as ``run_dir/config.yaml`` (on resume: the saved one, with the
    run-control keys given anew)."""
    path = os.path.join(run_dir, "config.yaml")
    resolved = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    if not isinstance(resolved, dict):
        raise TypeError("a run's config is a mapping")
    resolved["run_dir"] = run_dir
    return write_text(path, OmegaConf.to_yaml(OmegaConf.create(resolved)))


def run_train(composed: DictConfig, hydra_dir: str | None = None,
              overrides: list[str] | None = None) -> str:
    """Train as configured; return the run directory. ``overrides``: the command line's, which
    a resumed run checks against its saved config (None: every key of ``composed`` is checked).
    The entry of ``pushgrasp-train``: the composed config (on resume: the saved one) is typed
    here, once (``config.train_config``)."""
    from pushgrasp.apps.build import build_workcell
    from pushgrasp.apps.plot import plot_runs, read_log
    from pushgrasp.learning.trainer import Trainer

    run_dir = resolve_run_dir(composed.run_dir, bool(composed.resume), hydra_dir)
    if composed.resume:
        composed = resumed_config(composed, run_dir, overrides)
    cfg = train_config(composed)
    os.makedirs(run_dir, exist_ok=True)
    lc = learning_config(cfg, run_dir)
    if cfg.logger.tensorboard:  # a missing extra fails before anything is built
        require_tensorboard()
    log = os.path.join(run_dir, f"log.{lc.trainer.log_format}")
    if not cfg.resume and os.path.isfile(log) and os.path.getsize(log) > 0:
        raise FileExistsError(f"{run_dir} already holds a training run; continue it with "
                              f"resume=true run_dir={run_dir}, or choose another run_dir")
    perception = cfg.perception
    workcell = None
    if lc.trainer.actors > 0:  # Ape-X: Ray actors act, this process learns
        from pushgrasp.apps.build import workcell_factory
        from pushgrasp.distributed.learner import ApeXTrainer

        trainer = ApeXTrainer(lc, workcell_factory(cfg), cfg.ray, cfg.learner,
                              normalization=perception.normalize, change=perception.change)
    else:
        if cfg.learner.updates_per_transition != 1:
            raise ValueError("learner.updates_per_transition applies to trainer.actors > 0; "
                             "the single-process loop takes one update per transition")
        workcell = build_workcell(cfg, cfg.scenario, int(cfg.seed))
        workcell.connect()
        # the trainer refuses a used run_dir without resume=true: only then write the config
        trainer = Trainer(lc, workcell, normalization=perception.normalize,
                          change=perception.change)
    write_run_config(composed, run_dir)
    print(f"[train] {trainer.agent.describe()}", flush=True)
    label = str(cfg.ablation.name)
    curves_png = os.path.join(run_dir, "learning_curves.png")

    def refresh_plot() -> None:
        if os.path.isfile(trainer.log_path):
            plot_runs({label: read_log(trainer.log_path)}, curves_png, int(cfg.plot_window),
                      title=f"Training: {label} ({cfg.model.name})")

    stats = RunningStats(int(cfg.plot_window))
    if os.path.isfile(trainer.log_path):  # resumed: the bar starts from the logged history
        for row in read_log(trainer.log_path):
            stats.add(row)
    board = training_board(cfg, run_dir, trainer)
    total = int(cfg.iterations)
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=min(trainer.iteration, total), unit="it",
                   desc=f"train {label}", file=sys.stderr, dynamic_ncols=True)
    t0 = time.perf_counter()
    try:
        while trainer.iteration < total:
            row = trainer.step()
            stats.add(row)
            if board is not None:
                add_training_row(board, row, stats, trainer)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(stats.postfix())
            if cfg.plot_every and trainer.iteration % int(cfg.plot_every) == 0:
                refresh_plot()
    except KeyboardInterrupt:
        print(f"[train] interrupted at iteration {trainer.iteration}; continue with: "
              f"pushgrasp-train resume=true run_dir={run_dir}", file=sys.stderr)
    finally:  # Ctrl-C or a crash: keep a checkpoint and the curves of what was done
        trainer.close()
        if board is not None:
            board.close()
        if workcell is not None:
            workcell.disconnect()
        if bar is not None:
            bar.close()
        refresh_plot()
    print(f"[train] {trainer.iteration} iterations in {time.perf_counter() - t0:.0f} s; "
          f"run directory: {os.path.abspath(run_dir)}")
    return run_dir


@hydra_app("pushgrasp-train", "train")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    hc = HydraConfig.get()
    run_train(cfg, hc.runtime.output_dir, list(hc.overrides.task))


if __name__ == "__main__":
    main()
