"""twin_parity.py SIM_DIR TWIN_DIR [MORE_DIRS]: evaluations of the shipped policy side by side.

Reads each evaluation's episodes.jsonl (the same scenarios, runs and seed on robot=sim and
robot=twin; a run still in progress counts only its finished runs: a run is finished once a later
one has begun or the evaluation wrote report.json) and prints a markdown table per scenario:
completion with its 95 % Wilson interval, pooled grasp success with its Wilson interval
(successful grasps / grasp attempts), actions, and the faulted actions by kind; then whether each
later directory's completion lies inside the first's interval.
A saved log (NAME.episodes.jsonl.gz, as under docs/results/twin/) serves as a DIR.
An evaluation split over processes is given as NAME=DIR+DIR+...: each scenario's finished runs
are taken from the last of the directories that ran it, and the rows are labelled NAME.
Example: python docs/results/scripts/twin_parity.py runs/parity/sim runs/parity/twin
         python docs/results/scripts/twin_parity.py sim twin=twin_a+twin_b"""
import collections
import gzip
import json
import os
import sys

from pushgrasp.learning.metrics import metrics_from_log, wilson_interval


def finished_rows(path: str) -> list[dict]:
    """The finished runs' rows of an output directory, or of a saved NAME.episodes.jsonl.gz
    (finished throughout when its report, the same name ending in .md, lies beside it)."""
    rows = []
    if path.endswith(".episodes.jsonl.gz"):
        log, report = gzip.open(path, "rt"), path[:-len(".episodes.jsonl.gz")] + ".md"
    else:
        log, report = open(os.path.join(path, "episodes.jsonl")), os.path.join(path, "report.json")
    with log as f:
        for line in f:
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # the line being written
                pass
    if not os.path.isfile(report) and rows:
        last = (rows[-1]["scenario"], rows[-1]["run"])
        rows = [r for r in rows if (r["scenario"], r["run"]) != last]
    return rows


def share(k: int, n: int) -> str:
    if n == 0:
        return "-"
    lo, hi = wilson_interval(k, n)
    return f"{100.0 * k / n:.1f} ({lo:.1f}-{hi:.1f})"


def evaluation(arg: str) -> tuple[str, list[dict]]:
    """(label, finished rows) of DIR or NAME=DIR+DIR (see the module docstring)."""
    name, eq, parts = arg.partition("=")
    if not eq:
        label = os.path.basename(os.path.normpath(arg)).removesuffix(".episodes.jsonl.gz")
        return label, finished_rows(arg)
    by_scenario: dict[str, list[dict]] = {}
    for part in parts.split("+"):
        rows = finished_rows(part)
        for scenario in dict.fromkeys(r["scenario"] for r in rows):
            by_scenario[scenario] = [r for r in rows if r["scenario"] == scenario]
    return name, [r for rows in by_scenario.values() for r in rows]


labels, logs = {}, {}
for arg in sys.argv[1:]:
    label, rows = evaluation(arg)
    labels[arg], logs[arg] = label, rows
dirs = list(logs)
metrics = {d: metrics_from_log(rows) for d, rows in logs.items()}
print("| scenario | evaluation | runs | completion % (95 % CI) | grasp success % (95 % CI) | "
      "actions | faulted actions |")
print("|---|---|---|---|---|---|---|")
verdicts = []
for name in metrics[dirs[0]]:
    for d in dirs:
        m = metrics[d].get(name)
        label = labels[d]
        if m is None:
            print(f"| {name} | {label} | 0 | not run | | | |")
            continue
        done = round(m.completion * m.runs / 100.0)
        faults = collections.Counter(str(r["fault"]).split(":")[0] for r in logs[d]
                                     if r["scenario"] == name and r["fault"])
        print(f"| {name} | {label} | {m.runs} | {share(done, m.runs)} | "
              f"{share(m.grasp_successes, m.grasp_attempts)} | {m.actions} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(faults.items())) or '-'} |")
    base = metrics[dirs[0]][name]
    for d in dirs[1:]:
        m = metrics[d].get(name)
        if m is not None:
            inside = base.completion_low - 1e-9 <= m.completion <= base.completion_high + 1e-9
            verdicts.append(f"{name}: {labels[d]} completion "
                            f"{m.completion:.1f} % {'inside' if inside else 'OUTSIDE'} the "
                            f"{labels[dirs[0]]} interval "
                            f"{base.completion_low:.1f}-{base.completion_high:.1f} %")
print()
print("\n".join(verdicts))
