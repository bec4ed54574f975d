"""``make demo`` (``python -m pushgrasp.apps.demo``): the shipped policy at work, then training.

1. The shipped policy (``pushgrasp/models``, see ``learning.policy_file``) is evaluated on a
   challenging test case (VPG's test case 00 by default): its report (``report.md``,
   ``report.json``, Q-map PNGs), an MP4 of its first run and ``strip.png``, a strip of frames of
   that run (the camera view and the Q map of each chosen action).
2. A short training run of the ``light`` preset in the simulation shows that training runs; its
   report says how few iterations it had (the shipped policy's training is in docs/RESULTS.md).

    python -m pushgrasp.apps.demo                                  # defaults of conf/demo.yaml
    python -m pushgrasp.apps.demo iterations=30 runs=1
"""

from __future__ import annotations

import os
import time

import hydra
import numpy as np
from hydra import compose
from omegaconf import DictConfig

from pushgrasp.apps.cli import exit_on_user_error
from pushgrasp.apps.config import CONFIG_PATH, DemoAppConfig, register, typed

register()


def frame_strip(mp4: str, out: str, n: int = 6, height: int = 240) -> str | None:
    """``n`` evenly spaced frames of ``mp4`` side by side, each ``height`` pixels high, as PNG."""
    import cv2

    cap = cv2.VideoCapture(mp4)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    if not frames:
        return None
    pick = [frames[int(round(i))] for i in np.linspace(0, len(frames) - 1, min(n, len(frames)))]
    scaled = [cv2.resize(f, (int(f.shape[1] * height / f.shape[0]), height)) for f in pick]
    if not cv2.imwrite(out, np.hstack(scaled)):
        raise OSError(f"OpenCV cannot write {out}")
    return out


def run_demo(cfg: DemoAppConfig, out_dir: str) -> dict[str, str]:
    """Evaluate the shipped policy, then train briefly; return the paths written."""
    from pushgrasp.apps.eval import run_eval, safe_name
    from pushgrasp.apps.train import run_train

    t0 = time.perf_counter()
    scen = ",".join(str(s) for s in cfg.scenarios)
    eval_dir = os.path.join(out_dir, "shipped_policy")
    eval_cfg = compose("eval", overrides=[
        f"scenarios=[{scen}]", f"runs={int(cfg.runs)}", f"max_actions={int(cfg.max_actions)}",
        f"seed={int(cfg.seed)}", f"output_dir={eval_dir}", "video=true", *cfg.eval_overrides])
    paths = run_eval(eval_cfg, eval_dir)
    mp4 = os.path.join(eval_dir, "video", f"{safe_name(str(cfg.scenarios[0]))}.mp4")
    strip = frame_strip(mp4, os.path.join(eval_dir, "strip.png")) if os.path.isfile(mp4) else None
    t1 = time.perf_counter()
    train_dir = os.path.join(out_dir, "train")
    if int(cfg.iterations) > 0:
        train_cfg = compose("train", overrides=[
            "model=light", f"iterations={int(cfg.iterations)}", f"seed={int(cfg.seed)}",
            f"run_dir={train_dir}", *cfg.train_overrides])
        run_train(train_cfg)
    t2 = time.perf_counter()
    print(f"[demo] shipped policy on {scen}: {t1 - t0:.0f} s; report "
          f"{os.path.abspath(paths['markdown'])}" + (f"; frames {strip}" if strip else ""))
    if int(cfg.iterations) > 0:
        print(f"[demo] training the light preset for {int(cfg.iterations)} iterations (a "
              f"pipeline check, far from a trained policy): {t2 - t1:.0f} s; run {train_dir}")
    print(f"[demo] total {t2 - t0:.0f} s")
    if strip:
        paths["strip"] = strip
    paths["train_dir"] = train_dir
    return paths


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="demo")
def main(composed: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    cfg = exit_on_user_error("make demo", typed, composed, DemoAppConfig)
    out = str(cfg.output_dir) if cfg.output_dir else HydraConfig.get().runtime.output_dir
    exit_on_user_error("make demo", run_demo, cfg, out)


if __name__ == "__main__":
    main()
