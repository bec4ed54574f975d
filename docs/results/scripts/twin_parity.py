"""twin_parity.py SIM_DIR TWIN_DIR: the shipped policy on robot=sim and robot=twin side by side.

Reads the two evaluations' report.json and episodes.jsonl (the same scenarios, runs and seed)
and prints a markdown table per scenario: completion with its 95 % Wilson interval, pooled grasp
success with its Wilson interval (successful grasps / grasp attempts), actions, how the runs
ended, and the twin's faulted actions by kind; then whether the twin's completion lies inside
the sim's interval.
Example: python docs/results/scripts/twin_parity.py runs/parity/sim runs/parity/twin"""
import collections
import json
import os
import sys

from pushgrasp.learning.metrics import wilson_interval


def load(path: str) -> tuple[dict, list[dict]]:
    with open(os.path.join(path, "report.json")) as f:
        report = json.load(f)
    with open(os.path.join(path, "episodes.jsonl")) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return report, rows


def share(k: int, n: int) -> str:
    if n == 0:
        return "-"
    lo, hi = wilson_interval(k, n)
    return f"{100.0 * k / n:.1f} ({lo:.1f}-{hi:.1f})"


(sim, sim_rows), (twin, twin_rows) = load(sys.argv[1]), load(sys.argv[2])
print("| scenario | robot | runs | completion % (95 % CI) | grasp success % (95 % CI) | "
      "actions | runs ended by | faulted actions |")
print("|---|---|---|---|---|---|---|---|")
verdicts = []
for name in sim["scenarios"]:
    for label, report, rows in (("sim", sim, sim_rows), ("twin", twin, twin_rows)):
        sc = report["scenarios"].get(name)
        if sc is None:
            print(f"| {name} | {label} | - | not run | | | | |")
            continue
        m, runs = sc["metrics"], sc["runs"]
        done = sum(bool(r["completed"]) for r in runs)
        ended = collections.Counter(r["ended_by"] for r in runs)
        faults = collections.Counter(str(r["fault"]).split(":")[0] for r in rows
                                     if r["scenario"] == name and r["fault"])
        print(f"| {name} | {label} | {len(runs)} | {share(done, len(runs))} | "
              f"{share(m['grasp_successes'], m['grasp_attempts'])} | {m['actions']} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(ended.items()))} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(faults.items())) or '-'} |")
    if name in twin["scenarios"]:
        s, t = sim["scenarios"][name]["metrics"], twin["scenarios"][name]["metrics"]
        inside = s["completion_low"] - 1e-9 <= t["completion"] <= s["completion_high"] + 1e-9
        verdicts.append(f"{name}: twin completion {t['completion']:.1f} % "
                        f"{'inside' if inside else 'OUTSIDE'} the sim's "
                        f"{s['completion_low']:.1f}-{s['completion_high']:.1f} %")
print()
print("\n".join(verdicts))
