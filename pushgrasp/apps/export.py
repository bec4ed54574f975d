"""``pushgrasp-export``: a training run's checkpoint -> a small weights-only policy file.

    pushgrasp-export runs/train/<run> models/my_policy.pt
    pushgrasp-export runs/train/<run>/checkpoint.pt my_policy.pt --command "pushgrasp-train ..."

Writes ``<out>.pt`` (online Q-networks in fp32 with their configs, ``torch.load(...,
weights_only=True)``) and ``<out>.json`` (SHA-256, configs, provenance: the training command,
seed, iterations, wall time and grasp success over the last 200 attempts read from the run's
log, and the CPU of this machine). Evaluate it with ``pushgrasp-eval checkpoint=<out>.pt``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

from pushgrasp.apps.policy import checkpoint_file


def cpu_model() -> str:
    """This machine's CPU model name (``/proc/cpuinfo``), or the platform's processor string."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_provenance(run_dir: str, window: int = 200) -> dict:
    """Seed, iterations, wall time and the last-``window`` grasp success of a run's log."""
    out: dict = {}
    cfg_path = os.path.join(run_dir, "config.yaml")
    if os.path.isfile(cfg_path):
        from omegaconf import DictConfig, OmegaConf

        cfg = OmegaConf.load(cfg_path)
        if not isinstance(cfg, DictConfig):
            raise ValueError(f"{cfg_path} must hold a mapping (a run's config), not a list")
        out["seed"] = int(cfg.get("seed", 0))
        out["model"] = str(OmegaConf.select(cfg, "model.name"))
        out["ablation"] = str(OmegaConf.select(cfg, "ablation.name"))
        init = OmegaConf.select(cfg, "trainer.init_weights")
        if init:  # a fine-tuning: name the weights it started from, and their checksum
            from pushgrasp.learning.policy_file import sha256, shipped_or_path

            out["init_weights"] = str(init)
            path = shipped_or_path(str(init))
            if os.path.isfile(path):
                out["init_weights_sha256"] = sha256(path)
        scenario = OmegaConf.select(cfg, "scenario")
        if scenario is not None:
            out["scenario_during_training"] = OmegaConf.to_container(scenario, resolve=True)
        primitives = OmegaConf.select(cfg, "primitives")
        if primitives is not None:  # pushgrasp-eval notes an evaluation that differs
            out["primitives_during_training"] = OmegaConf.to_container(primitives, resolve=True)
    log_path = os.path.join(run_dir, "log.jsonl")
    if os.path.isfile(log_path):
        rows = []
        with open(log_path) as f:
            for line in f:
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:
                    break
        grasps = [r for r in rows if r.get("primitive") == "grasp"][-window:]
        out["log_iterations"] = len(rows)
        out["wall_seconds_in_iterations"] = round(sum(r.get("seconds_total", 0.0)
                                                      for r in rows), 1)
        if grasps:
            out[f"grasp_success_last_{window}"] = round(
                sum(bool(r["grasp_success"]) for r in grasps) / len(grasps), 4)
    return out


def main(argv: list[str] | None = None) -> int:
    from pushgrasp.learning.checkpoint import CheckpointError
    from pushgrasp.learning.policy_file import export_policy

    ap = argparse.ArgumentParser(prog="pushgrasp-export",
                                 description=(__doc__ or "").split("\n")[0])
    ap.add_argument("checkpoint", help="a training run directory or its checkpoint.pt")
    ap.add_argument("out", help="the policy file to write (.pt; a .json sidecar goes beside it)")
    ap.add_argument("--command", default=None, help="the training command, for the record")
    args = ap.parse_args(argv)
    if not args.out.endswith(".pt"):
        print(f"pushgrasp-export: out={args.out!r} must end in .pt", file=sys.stderr)
        return 2
    try:
        ckpt = checkpoint_file(args.checkpoint)
        prov = {"checkpoint": os.path.abspath(ckpt), "cpu_at_export": cpu_model(),
                **run_provenance(os.path.dirname(os.path.abspath(ckpt)))}
        if args.command:
            prov["command"] = args.command
        meta = export_policy(ckpt, args.out, prov)
    except (FileNotFoundError, CheckpointError, ValueError) as exc:
        print(f"pushgrasp-export: {exc}", file=sys.stderr)
        return 2
    size = os.path.getsize(args.out)
    print(f"[export] {args.out}: {size / 1e3:.0f} kB, {meta['iterations']} iterations, "
          f"sha256 {meta['sha256'][:16]}...")
    return 0


if __name__ == "__main__":
    sys.exit(main())
