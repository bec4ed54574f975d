"""``pushgrasp-bench``: run the sub-benchmarks of the modules, print one table, write JSON.

    pushgrasp-bench                     # suite=all
    pushgrasp-bench suite=kinematics    # kinematics|sim|control|perception|learning|real|twin|all
    pushgrasp-bench suite=distributed   # Ape-X throughput for 1 and 2 actors (needs Ray)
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

from omegaconf import DictConfig

from pushgrasp.apps.cli import UserError, hydra_app
from pushgrasp.apps.config import BenchAppConfig, register, typed
from pushgrasp.atomic import atomic_file
from pushgrasp.bench.measurement import Measurement, format_table

register()

SUITES = {
    "kinematics": "pushgrasp.bench.kinematics",
    "sim": "pushgrasp.bench.sim",
    "control": "pushgrasp.bench.control",
    "perception": "pushgrasp.bench.perception",
    "learning": "pushgrasp.bench.learning",
    "distributed": "pushgrasp.bench.distributed",
    "real": "pushgrasp.bench.real",
    "twin": "pushgrasp.bench.twin",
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


def write_json_atomic(path: str, payload: dict) -> None:
    with atomic_file(path) as f:
        json.dump(payload, f, indent=2)


@hydra_app("pushgrasp-bench", "bench")
def main(composed: DictConfig) -> None:
    cfg = typed(composed, BenchAppConfig)
    suite = str(cfg.suite)
    if suite != "all" and suite not in SUITES:
        raise UserError(f"unknown suite={suite!r}; choose one of {sorted(SUITES)} or 'all'")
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
