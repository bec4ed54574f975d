"""``pushgrasp-bench``: run the sub-benchmarks of the modules, print one table, write JSON.

    pushgrasp-bench                     # suite=all
    pushgrasp-bench suite=kinematics    # kinematics|sim|control|perception|learning|real|all
    pushgrasp-bench quick=true          # fewer repetitions (smoke run)

Every performance figure in the README comes from this one command.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import sys
import time

import hydra
from omegaconf import DictConfig

from pushgrasp.apps.config import CONFIG_PATH, register
from pushgrasp.atomic import atomic_file
from pushgrasp.benchmark import Measurement

register()

SUITES = {
    "kinematics": "pushgrasp.kinematics.bench",
    "sim": "pushgrasp.hal.sim.bench",
    "control": "pushgrasp.control.bench",
    "perception": "pushgrasp.perception.bench",
    "learning": "pushgrasp.learning.bench",
    "real": "pushgrasp.hal.real.bench",
}


def run_suites(names: list[str], quick: bool) -> list[Measurement]:
    """Import and run each named suite; a suite that fails is reported as a failed row."""
    rows: list[Measurement] = []
    for name in names:
        t0 = time.perf_counter()
        try:
            module = importlib.import_module(SUITES[name])
            rows.extend(module.run(quick=quick))
        except Exception as exc:  # report, keep going with the other suites
            rows.append(Measurement(name, "suite failed", float("nan"), "", "", False, repr(exc)))
        print(f"[bench] {name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return rows


def format_table(rows: list[Measurement]) -> str:
    header = f"{'suite':<11} {'benchmark':<52} {'value':>12} {'unit':<8} {'target':<16} ok"
    lines = [header, "-" * len(header)]
    for r in rows:
        ok = "" if r.ok is None else ("yes" if r.ok else "NO")
        lines.append(
            f"{r.suite:<11} {r.name:<52} {r.value:>12.4g} {r.unit:<8} {r.target:<16} {ok}"
            + (f"  ({r.note})" if r.note else "")
        )
    return "\n".join(lines)


def write_json_atomic(path: str, payload: dict) -> None:
    with atomic_file(path) as f:
        json.dump(payload, f, indent=2)


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="bench")
def main(cfg: DictConfig) -> None:
    suite = str(cfg.suite)
    if suite != "all" and suite not in SUITES:
        raise SystemExit(f"bench: unknown suite={suite!r}; choose one of {sorted(SUITES)} or 'all'")
    names = list(SUITES) if suite == "all" else [suite]
    rows = run_suites(names, quick=bool(cfg.quick))
    print(format_table(rows))
    payload = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": sys.version},
        "quick": bool(cfg.quick),
        "results": [r.as_dict() for r in rows],
    }
    write_json_atomic(str(cfg.output), payload)
    print(f"[bench] wrote {os.path.abspath(str(cfg.output))}")


if __name__ == "__main__":
    main()
