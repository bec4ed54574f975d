"""``pushgrasp-plot``: learning curves of one or more training runs (the paper's Figs 14-15).

    pushgrasp-plot runs/train/2026-01-01_10-00-00                 # one run
    pushgrasp-plot runs/multirun/2026-01-01_10-00-00 --out ablations.png   # every run under it
    pushgrasp-plot a/log.jsonl b/log.csv --window 200 --labels full grasp_only
    pushgrasp-plot f0.jsonl.gz f1.jsonl.gz g0.jsonl.gz --labels full full grasp_only --table

Every line is a moving success rate over one stated window, ``window`` attempts of its own
kind (default 200), named on the y axis: solid lines, grasp success over the last ``window``
grasp attempts, against the training iteration; dotted lines, same colour, "push then grasp"
success, over the last ``window`` grasps that directly followed a successful push. Where
fewer attempts than the window have been made, the rate is over those made so far.
A path may be a training log (``.jsonl`` or ``.csv``, one row per iteration with at least
``primitive``, ``grasp_success`` and ``change_detected``), a run directory holding one, or a
folder of run directories (a hydra multirun); each run is labelled with its ablation (read from
the run's ``config.yaml``) or else its folder name. The PNG goes to ``--out``, by default
``learning_curves.png`` in the first path's run or multirun directory (beside a log file given
directly), never the current directory; its path is printed. Gzipped logs (``.jsonl.gz``,
``.csv.gz``) are read as they are.

``--table`` also prints, as Markdown, each run's rate over the last ``window`` grasps at every
``--marks`` iteration, its peak, and its success over *every* grasp of its last ``--late``
iterations (many more grasps than one window holds, so a steadier figure than the window's
end); runs that share a label are taken as seeds of one method (one arm of
Fig. 14) and get a second table with the mean and range of those figures over their seeds.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from pushgrasp.learning.metrics import moving_success_rate, push_then_grasp_flags

LOG_NAMES = ("log.jsonl", "train_log.jsonl", "log.csv", "train_log.csv")
LOG_SUFFIXES = (".jsonl", ".csv", ".jsonl.gz", ".csv.gz")


class LogError(ValueError):
    """A training log that cannot be read; the message names the file."""


def _truth(v) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("1", "true", "yes", "1.0")
    return bool(v)


def read_log(path: str) -> list[dict]:
    """Rows of a training log (JSONL or CSV)."""
    rows: list[dict] = []
    if not path.endswith(LOG_SUFFIXES):
        raise LogError(f"{path}: a training log ends in one of {', '.join(LOG_SUFFIXES)}")
    opener = gzip.open if path.endswith(".gz") else open
    try:
        with opener(path, "rt", newline="") as f:
            if path.endswith((".csv", ".csv.gz")):
                rows = [dict(r) for r in csv.DictReader(f)]
            else:
                lines = [(n, ln) for n, ln in enumerate(f.read().splitlines(), 1) if ln.strip()]
                for k, (n, line) in enumerate(lines):
                    try:
                        rows.append(json.loads(line))
                    except json.JSONDecodeError as exc:
                        # a run killed mid-write leaves a torn last line: ignore only that one
                        if k == len(lines) - 1:
                            break
                        raise LogError(f"{path}:{n}: not a JSON line ({exc})") from None
    except (OSError, EOFError) as exc:  # gzip: a truncated or non-gzip file
        raise LogError(f"cannot read training log {path}: {exc}") from None
    need = ("primitive", "grasp_success", "change_detected")
    if rows and any(k not in rows[0] for k in need):
        raise LogError(f"{path}: a training log row needs fields {need}, got {sorted(rows[0])}")
    return rows


def find_logs(path: str) -> list[str]:
    """Training logs at ``path``: the file, the log of a run dir, or of every run under it."""
    if os.path.isfile(path):
        return [path]
    if not os.path.isdir(path):
        raise LogError(f"no such training log or run directory: {path}")
    for name in LOG_NAMES:
        if os.path.isfile(os.path.join(path, name)):
            return [os.path.join(path, name)]
    found = []
    for root, _dirs, files in sorted(os.walk(path)):
        for name in LOG_NAMES:
            if name in files:
                found.append(os.path.join(root, name))
                break
    if not found:
        raise LogError(f"no training log ({' or '.join(LOG_NAMES)}) under {path}")
    return sorted(found)


def run_label(log_path: str) -> str:
    """A log named as a run writes it (``log.jsonl``...): the run's ablation name from its
    ``config.yaml``, else the run folder's name; any other log file: its own name, less the
    suffix (``s2_f0.jsonl.gz`` -> ``s2_f0``)."""
    name = os.path.basename(log_path)
    if name not in LOG_NAMES:
        for suffix in sorted(LOG_SUFFIXES, key=len, reverse=True):
            if name.endswith(suffix):
                return name[: -len(suffix)]
        return name
    run_dir = os.path.dirname(os.path.abspath(log_path))
    cfg = os.path.join(run_dir, "config.yaml")
    if os.path.isfile(cfg):
        try:
            from omegaconf import OmegaConf

            c = OmegaConf.load(cfg)
            name = OmegaConf.select(c, "ablation.name")
            if name:
                return str(name)
        except Exception:  # an unreadable config only costs the label
            pass
    return os.path.basename(run_dir)


def curves(rows: Sequence[Mapping], window: int) -> dict[str, tuple[list[int], list[float]]]:
    """Grasp success and push-then-grasp success against iteration, each a moving rate over
    the last ``window`` attempts of its kind."""
    its = [int(r.get("iteration", i)) for i, r in enumerate(rows)]
    prims = [str(r["primitive"]) for r in rows]
    g_ok = [_truth(r["grasp_success"]) for r in rows]
    p_ok = [p == "push" and _truth(r["change_detected"]) for p, r in zip(prims, rows, strict=True)]
    grasp_idx = [i for i, p in enumerate(prims) if p == "grasp"]
    grasp = ([its[i] for i in grasp_idx],
             moving_success_rate([g_ok[i] for i in grasp_idx], window))
    ptg = push_then_grasp_flags(prims, g_ok, p_ok)
    ptg_curve = ([its[i] for i, _ in ptg],
                 moving_success_rate([ok for _, ok in ptg], window))
    return {"grasp": grasp, "push_then_grasp": ptg_curve}


@dataclass(frozen=True)
class RunSummary:
    """One run's training figures: grasp success over the last ``window`` grasp attempts
    after each mark iteration (``None`` where the run is shorter), at its end, at its peak
    (once ``window`` grasps are made), and over every grasp of its last ``late`` iterations."""

    iterations: int
    grasps: int
    at: dict[int, float | None]
    final: float
    peak: float
    peak_iteration: int
    late: float


def summarize(rows: Sequence[Mapping], window: int = 200, marks: Sequence[int] = (),
              late: int = 1000) -> RunSummary:
    """The figures of :class:`RunSummary` for one training log; "at mark m" counts the
    grasps of iterations ``0 .. m-1``, so at 3000 is the end of a 3000-iteration run."""
    if window < 1 or late < 1:
        raise ValueError(f"window and late must be >= 1, got {window} and {late}")
    its = [int(r.get("iteration", i)) for i, r in enumerate(rows)]
    grasps = [(it, _truth(r["grasp_success"])) for it, r in zip(its, rows, strict=True)
              if str(r["primitive"]) == "grasp"]
    if not grasps:
        raise LogError("a training log with no grasp attempt has no grasp success to summarise")
    ok = [g for _, g in grasps]
    rate = moving_success_rate(ok, window)
    n_iter = max(its) + 1
    at: dict[int, float | None] = {}
    for m in marks:
        made = sum(1 for it, _ in grasps if it < m)
        at[m] = None if m > n_iter or made == 0 else rate[made - 1]
    full = range(min(window, len(ok)) - 1, len(ok))  # points with a whole window behind them
    best = max(full, key=lambda i: (rate[i], -i))
    tail = [g for it, g in grasps if it >= n_iter - late]
    return RunSummary(iterations=n_iter, grasps=len(ok), at=at, final=rate[-1],
                      peak=rate[best], peak_iteration=grasps[best][0],
                      late=sum(tail) / len(tail) if tail else float("nan"))


def _cell(v: float | None) -> str:
    return "-" if v is None or v != v else f"{v:.3f}"


def summary_tables(runs: Mapping[str, Sequence[Mapping]], window: int = 200,
                   marks: Sequence[int] = (), late: int = 1000) -> str:
    """Markdown: one row per run (:func:`summarize`), then, where runs share a label (a label
    repeated as ``name'``, ``name''`` by :func:`main`), the mean and range over those seeds."""
    sums: dict[str, RunSummary] = {}
    for label, rows in runs.items():
        try:
            sums[label] = summarize(rows, window, marks, late)
        except LogError as exc:
            raise LogError(f"run {label!r}: {exc}") from None
    head = ["run", *[f"@{m}" for m in marks], "end", "peak (iteration)",
            f"all grasps, last {late} it.", "iterations", "grasps"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, s in sums.items():
        lines.append("| " + " | ".join([label, *[_cell(s.at[m]) for m in marks], _cell(s.final),
                                        f"{_cell(s.peak)} ({s.peak_iteration})", _cell(s.late),
                                        str(s.iterations), str(s.grasps)]) + " |")
    groups: dict[str, list[RunSummary]] = {}
    for label, s in sums.items():
        groups.setdefault(label.rstrip("'"), []).append(s)
    if any(len(g) > 1 for g in groups.values()):
        def spread(vals: list[float]) -> str:
            vals = [v for v in vals if v == v]
            if not vals:
                return "-"
            mean = sum(vals) / len(vals)
            return f"{mean:.3f} ({min(vals):.3f}-{max(vals):.3f})" if len(vals) > 1 else _cell(mean)
        lines += ["", f"| method | seeds | end, mean (range) | all grasps, last {late} it., "
                      "mean (range) |", "|---|---|---|---|"]
        for name, g in groups.items():
            lines.append(f"| {name} | {len(g)} | {spread([s.final for s in g])} | "
                         f"{spread([s.late for s in g])} |")
    return "\n".join(lines) + "\n"


def plot_runs(runs: Mapping[str, Sequence[Mapping]], out: str, window: int = 200,
              title: str = "Grasp success during training") -> str:
    """Draw the curves of every run into one PNG (written atomically); return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pushgrasp.apps.report import _atomic

    fig, ax = plt.subplots(figsize=(8, 5), dpi=100)
    for k, (label, rows) in enumerate(runs.items()):
        c = curves(rows, window)
        color = f"C{k % 10}"
        ax.plot(*c["grasp"], color=color, label=f"{label}: grasp success")
        if c["push_then_grasp"][0]:
            ax.plot(*c["push_then_grasp"], color=color, linestyle=":",
                    label=f"{label}: push then grasp")
    ax.set_xlabel("training iteration")
    ax.set_ylabel(f"success rate over the last {window} attempts\n"
                  f"(grasps; dotted: grasps right after a successful push)")
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    if runs:
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    try:
        _atomic(out, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)
    return out


def default_out(path: str) -> str:
    """``learning_curves.png`` in the directory that ``path`` (a run, a multirun or a log) names."""
    folder = path if os.path.isdir(path) else os.path.dirname(os.path.abspath(path))
    return os.path.join(folder, "learning_curves.png")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="pushgrasp-plot",
                                 description=(__doc__ or "").split("\n")[0])
    ap.add_argument("paths", nargs="+", help="training logs, run dirs or multirun dirs")
    ap.add_argument("--window", type=int, default=200, help="moving window, in grasp attempts")
    ap.add_argument("--labels", nargs="*", help="one label per run, in the order found")
    ap.add_argument("--out", default=None, help="PNG to write (default: learning_curves.png in "
                    "the first path's run directory)")
    ap.add_argument("--table", action="store_true", help="also print each run's figures (and "
                    "each label's mean over its seeds) as Markdown")
    ap.add_argument("--marks", nargs="*", type=int, default=None, help="iterations for --table "
                    "(default: every 500 up to the longest run)")
    ap.add_argument("--late", type=int, default=1000, help="--table's last-iterations span for "
                    "the success over every grasp in it (default 1000)")
    args = ap.parse_args(argv)
    try:
        logs = [log for p in args.paths for log in find_logs(p)]
        if args.labels and len(args.labels) != len(logs):
            raise LogError(f"--labels gives {len(args.labels)} names for {len(logs)} runs")
        runs = {}
        for i, log in enumerate(logs):
            label = args.labels[i] if args.labels else run_label(log)
            while label in runs:
                label += "'"
            runs[label] = read_log(log)
        if args.window < 1:
            raise LogError(f"--window must be >= 1, got {args.window}")
        if args.late < 1:
            raise LogError(f"--late must be >= 1 iteration, got {args.late}")
        if args.marks is not None and any(m < 1 for m in args.marks):
            raise LogError(f"--marks are iteration counts >= 1, got {args.marks}")
        table = None
        if args.table:
            longest = max((len(r) for r in runs.values()), default=0)
            marks = args.marks if args.marks is not None else list(range(500, longest + 1, 500))
            table = summary_tables(runs, args.window, marks, args.late)
    except LogError as exc:
        print(f"pushgrasp-plot: {exc}", file=sys.stderr)
        return 2
    if table is not None:
        print(table, end="")
    out = plot_runs(runs, args.out or default_out(args.paths[0]), args.window)
    print(f"[plot] {len(runs)} run(s) -> {os.path.abspath(out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
