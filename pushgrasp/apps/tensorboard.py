"""TensorBoard event files of training and evaluation (``logger.tensorboard=true``; the optional
``tensorboard`` extra: ``pip install 'pushgrasp[tensorboard]'``).

The JSONL logs stay the record (``pushgrasp-plot`` reads them); these files only let TensorBoard
(or Weights & Biases, which reads them) follow a run. They are written with PyTorch's
``torch.utils.tensorboard.SummaryWriter`` under ``<run or output dir>/tb/``.

Training (:class:`TrainingBoard`), one point per iteration at step = ``iteration`` of the log:

* ``success/grasp_<N>``, ``success/push_<N>``: the share of successful grasps, and of pushes
  that changed the scene, over the last N (``plot_window``, 200) attempts of each: the moving
  rates of the learning curves (Figs 14-15);
* ``train/loss``, ``train/td_error``, ``train/epsilon``, ``train/q_value`` (of the action
  taken), ``train/label``, ``train/reward``, ``train/learning_rate`` (the optimiser's, after
  the iteration's update);
* ``seconds/<part>``: every ``seconds_*`` field of the row (sim, perception, network, select,
  label, update, total; with Ray actors also actor and learner);
* with Ray actors (``trainer.actors > 0``) ``throughput/*``: transitions/s in all and per actor,
  updates/s, the learner's busy share, the replay ratio and the actors replaced, since the start.

A resumed run continues at the checkpoint's iteration: the writer purges every point at or
after it (TensorBoard's ``purge_step``), so the steps that the crashed run logged after its last
checkpoint and the resumed run logs again appear once, with the resumed run's values.

Evaluation (:class:`EvaluationBoard`), at step = the checkpoint's training iterations (0 where
unknown), so evaluations of successive checkpoints line up: ``<scenario>/<metric>`` for every
metric of the report (completion, grasp success, action efficiency, grasp-to-push ratio, ...);
per run, at step = run, ``<scenario>/run/<count>`` (actions, grasp successes, objects removed,
completed) and, with ``logger.qmap_images=true``, ``<scenario>/qmap``: the Q map of the run's
first decision (``apps.report.qmap_image``).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pushgrasp.apps.config import TrainAppConfig

INSTALL_HINT = "pip install 'pushgrasp[tensorboard]'"
TB_DIR = "tb"
TRAIN_SCALARS = ("loss", "td_error", "epsilon", "q_value", "label", "reward")
THROUGHPUT = ("transitions_per_s", "updates_per_s", "learner_busy", "replay_ratio",
              "actors_replaced")
RUN_COUNTS = ("actions", "grasp_attempts", "grasp_successes", "push_successes",
              "objects_removed", "completed")


def require_tensorboard(key: str = "logger.tensorboard=true") -> type:
    """PyTorch's ``SummaryWriter``, or a ``ValueError`` in one line with the install command."""
    try:
        import tensorboard  # noqa: F401  (SummaryWriter needs it; torch alone imports lazily)
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ValueError(f"{key} needs TensorBoard, which is not installed: "
                         f"{INSTALL_HINT}") from None
    return SummaryWriter


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


class TrainingBoard:
    """Scalars of a training run's log rows (see the module docstring)."""

    def __init__(self, run_dir: str, window: int, start_iteration: int = 0) -> None:
        writer = require_tensorboard()
        self.window = int(window)
        self.writer = writer(os.path.join(run_dir, TB_DIR),
                             purge_step=int(start_iteration) if start_iteration > 0 else None)

    def add(self, row: dict, grasp_rate: float, push_rate: float,
            learning_rate: float | None = None, throughput: dict | None = None) -> None:
        """The points of one iteration's log ``row`` and the running rates after it."""
        step, w = int(row["iteration"]), self.writer
        for tag, value in ((f"success/grasp_{self.window}", grasp_rate),
                           (f"success/push_{self.window}", push_rate),
                           ("train/learning_rate", learning_rate)):
            if _finite(value):
                w.add_scalar(tag, value, step)
        for key in TRAIN_SCALARS:
            if _finite(row.get(key)):
                w.add_scalar(f"train/{key}", row[key], step)
        for key, value in row.items():
            if key.startswith("seconds_") and _finite(value):
                w.add_scalar(f"seconds/{key.removeprefix('seconds_')}", value, step)
        if throughput:
            for key in THROUGHPUT:
                if _finite(throughput.get(key)):
                    w.add_scalar(f"throughput/{key}", throughput[key], step)
            for i, rate in enumerate(throughput.get("transitions_per_s_per_actor", ())):
                w.add_scalar(f"throughput/actor_{i}_transitions_per_s", rate, step)

    def close(self) -> None:
        self.writer.close()


def training_board(cfg: TrainAppConfig, run_dir: str, trainer: Any) -> TrainingBoard | None:
    """The board of ``logger.tensorboard=true`` for ``trainer`` (from its current iteration,
    after a resume), else None."""
    if not bool(cfg.logger.tensorboard):
        return None
    return TrainingBoard(run_dir, int(cfg.plot_window), int(trainer.iteration))


def add_training_row(board: TrainingBoard, row: dict, stats: Any, trainer: Any) -> None:
    """``row`` with the running rates of ``stats`` (``apps.train.RunningStats``), the
    trainer's learning rate and, for the Ray learner, its throughput."""
    groups = getattr(getattr(getattr(trainer, "agent", None), "optimizer", None),
                     "param_groups", None)
    rate = getattr(trainer, "throughput", None)  # the Ray learner's: a dict of rates
    grasp, push = stats.rates()
    throughput: Any = rate() if callable(rate) else None
    board.add(row, grasp, push, float(groups[0]["lr"]) if groups else None, throughput)


class EvaluationBoard:
    """Metrics of an evaluation's scenarios, and per run its counts and first Q map."""

    def __init__(self, out_dir: str, step: int | None) -> None:
        writer = require_tensorboard()
        self.step = int(step or 0)
        self.writer = writer(os.path.join(out_dir, TB_DIR))

    def run(self, scenario: str, run: int, result: Any, qmap: Any = None) -> None:
        """Run ``run`` of ``scenario``: its counts (``learning.metrics.RunResult``) and the
        RGB image ``qmap`` (H, W, 3) uint8, if given."""
        for key in RUN_COUNTS:
            self.writer.add_scalar(f"{scenario}/run/{key}", float(getattr(result, key)), run)
        if qmap is not None:
            self.writer.add_image(f"{scenario}/qmap", qmap, run, dataformats="HWC")

    def scenario(self, scenario: str, metrics: Any) -> None:
        """Every finite metric of ``metrics`` (``learning.metrics.ScenarioMetrics``)."""
        for key, value in metrics.as_dict().items():
            if _finite(value):
                self.writer.add_scalar(f"{scenario}/{key}", value, self.step)

    def close(self) -> None:
        self.writer.close()
