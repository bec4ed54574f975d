"""``make demo`` (``python -m pushgrasp.apps.demo``): train briefly, evaluate, print the report.

A short training run of the ``light`` model preset in the simulation, then an evaluation of its
last checkpoint on a challenging test case, with the full report (``report.md``, ``report.json``,
Q-map PNGs). Sized to finish in under 10 minutes on a 2-core CPU; the numbers of so short a run
say that the pipeline works, not how well the method does (that takes the paper's 3000
iterations: ``pushgrasp-train model=light``).

    python -m pushgrasp.apps.demo                                  # defaults of conf/demo.yaml
    python -m pushgrasp.apps.demo iterations=30 runs=1 'eval_overrides=[video=true]'
"""

from __future__ import annotations

import os
import time

import hydra
from hydra import compose
from omegaconf import DictConfig

from pushgrasp.apps.config import CONFIG_PATH, exit_on_user_error, register

register()


def run_demo(cfg: DictConfig, out_dir: str) -> dict[str, str]:
    """Train, then evaluate; return the report paths. Needs an initialised Hydra (compose)."""
    from pushgrasp.apps.eval import run_eval
    from pushgrasp.apps.train import run_train

    t0 = time.perf_counter()
    train_dir = os.path.join(out_dir, "train")
    train_cfg = compose("train", overrides=[
        "model=light", f"iterations={int(cfg.iterations)}", f"seed={int(cfg.seed)}",
        f"run_dir={train_dir}", *cfg.train_overrides])
    run_train(train_cfg)
    t1 = time.perf_counter()
    scen = ",".join(str(s) for s in cfg.scenarios)
    eval_dir = os.path.join(out_dir, "eval")
    eval_cfg = compose("eval", overrides=[
        f"checkpoint={train_dir}", f"scenarios=[{scen}]", f"runs={int(cfg.runs)}",
        f"max_actions={int(cfg.max_actions)}", f"seed={int(cfg.seed)}",
        f"output_dir={eval_dir}", *cfg.eval_overrides])
    paths = run_eval(eval_cfg, eval_dir)
    t2 = time.perf_counter()
    print(f"[demo] training {t1 - t0:.0f} s, evaluation {t2 - t1:.0f} s, total {t2 - t0:.0f} s")
    print(f"[demo] report: {os.path.abspath(paths['markdown'])}")
    return paths


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="demo")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out = str(cfg.output_dir) if cfg.output_dir else HydraConfig.get().runtime.output_dir
    exit_on_user_error("make demo", run_demo, cfg, out)


if __name__ == "__main__":
    main()
