"""``pushgrasp-bench suite=twin``: the digital twin's speed beside the simulation's.

* **One evaluation run**, wall time: the shipped policy on ``challenging/00``, one run of at
  most 10 actions (quick: 2), seed 0, through ``pushgrasp.apps.eval.evaluate`` (policy loading
  not timed; building the cell, the episode and its online learning timed), on ``robot=sim``
  and on ``robot=twin`` at ``time_scale`` 1 and 4 (a protective stop during the run is unlocked
  without asking: ``robot.confirm_unlock=true``). Each row notes the actions taken and the time
  per action: the twin's actions follow from its own observations, so a run on it may take
  other actions than the simulation's.
* **Late RTDE packages while MuJoCo renders the camera**, at 500 Hz (e-Series) and 125 Hz
  (CB3): the twin's controller streams ``rtde.DEFAULT_OUTPUTS`` at its rate to an RTDE client
  in the same process (as the adapters are) for 10 s (quick: 3 s) while the main thread reads
  ``RealSenseCamera`` on the twin's software_device back to back (one MuJoCo render each, under
  the controller's lock: the worst case; an evaluation renders once per action), with a 10-block
  scene on the table; and for as long with the camera idle, for comparison.

  A package is *late* when it arrives more than one controller period (wall time) after it was
  due, one period after the package before it (``late_packages``): each missed deadline of the
  controller's loop, or of the client reading it, counts once. Target: under 1 %. Also noted:
  how many of the late packages the controller already sent late (the same rule on its send
  times, ``late_when_sent``; the others were late in the receiver only), the longest gap
  between two packages, how far the controller's clock fell behind wall time (its loop drops a
  backlog of more than 20 ms rather than burst), and whether the OS granted SCHED_FIFO to the
  controller's loop and the receiver (``robot.realtime_priority``,
  ``robot.real.rtde_rt_priority``; the client is built with the adapters' priority).

The controller and the client share this process's interpreter with the renders, as in
``pushgrasp-eval robot=twin``; the machine's other load shows in these figures.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections import deque
from dataclasses import replace

import numpy as np

from pushgrasp.bench.measurement import Measurement, at_most

SUITE = "twin"
SCENARIO = "challenging/00"
RATES = (500.0, 125.0)
LATE_TARGET = 1.0  # % of packages
UNLOCK = "robot.confirm_unlock=true"  # a protective stop mid-run is unlocked, as in the tests


def late_packages(ts: np.ndarray, rx: np.ndarray, period: float,
                  time_scale: float = 1.0) -> np.ndarray:
    """Which packages came late (bool per package; the first is on time by definition).

    ``ts``: controller timestamps (s); ``rx``: arrival wall times (s); ``period``: controller
    seconds per package. Package i is late if it arrived more than one period (wall time:
    ``period / time_scale``) after it was due, one timestamp step after package i - 1 arrived:
    ``rx_i - rx_{i-1} > (ts_i - ts_{i-1} + period) / time_scale``. A stall late by several
    periods counts once; the packages sent in a burst after it arrive early, not late."""
    ts, rx = np.asarray(ts, dtype=float), np.asarray(rx, dtype=float)
    late = np.zeros(len(ts), dtype=bool)
    late[1:] = np.diff(rx) > (np.diff(ts) + period) / float(time_scale)
    return late


def late_when_sent(ts: np.ndarray, late: np.ndarray, sent: np.ndarray, period: float,
                   time_scale: float = 1.0) -> np.ndarray:
    """Which of the ``late`` packages (``late_packages``) the controller already sent late, by
    the same rule applied to its send times (``sent``: rows of controller timestamp, wall time
    sent, as ``FakeURController.sent_log``); the others were late only in the receiver."""
    ts = np.asarray(ts, dtype=float)
    sent = np.asarray(sent, dtype=float).reshape(-1, 2)
    at = dict(zip(np.round(sent[:, 0] / period).astype(int), sent[:, 1], strict=True))
    out = np.zeros(len(ts), dtype=bool)
    for i in np.flatnonzero(late):
        a, b = at.get(round(ts[i - 1] / period)), at.get(round(ts[i] / period))
        if a is not None and b is not None:
            out[i] = b - a > (ts[i] - ts[i - 1] + period) / float(time_scale)
    return out


def longest_gap(rx: np.ndarray) -> float:
    """Longest wall time (s) between two packages."""
    return float(np.diff(np.asarray(rx, dtype=float)).max()) if len(rx) > 1 else 0.0


def _compose_eval(overrides: list[str]):
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():  # inside pushgrasp-bench: same search path
        return compose("eval", overrides=overrides)
    with initialize_config_module(config_module="pushgrasp.conf", version_base="1.3"):
        return compose("eval", overrides=overrides)


def eval_run_seconds(robot: list[str], max_actions: int, seed: int = 0
                     ) -> tuple[float, int, int]:
    """(wall seconds, actions, faulted actions) of one evaluation run of ``SCENARIO`` on the
    robot given by the ``robot`` overrides (see module docstring)."""
    from pushgrasp.apps.config import eval_config
    from pushgrasp.apps.eval import evaluate, merged_model_config, with_shipped_policy
    from pushgrasp.apps.policy import greedy_policy

    with tempfile.TemporaryDirectory(prefix="pushgrasp-bench-twin-") as out:
        cfg = _compose_eval([*robot, f"scenarios=[{SCENARIO}]", "runs=1",
                             f"max_actions={max_actions}", f"seed={seed}", f"output_dir={out}",
                             "progress=false"])
        cfg = merged_model_config(with_shipped_policy(eval_config(cfg)))
        policy = greedy_policy(cfg)
        t0 = time.perf_counter()
        paths = evaluate(cfg, policy, out)
        seconds = time.perf_counter() - t0
        with open(paths["episodes"]) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    actions = [r for r in rows if r.get("primitive")]
    return seconds, len(actions), sum(1 for r in actions if r.get("fault"))


def stream_while_rendering(rate: float, seconds: float, render: bool,
                           time_scale: float = 1.0) -> dict[str, float]:
    """Receive the twin's RTDE stream for ``seconds`` with the camera read back to back
    (``render``) or idle; late share (%), renders/s, controller clock lag (%)."""
    from pushgrasp.hal.real import rtde
    from pushgrasp.hal.twin.cell import TwinCell
    from pushgrasp.hal.twin.config import TwinConfig

    cfg = TwinConfig(controller_rate=rate, time_scale=time_scale)
    cfg.real = replace(cfg.real, camera=replace(cfg.real.camera, warmup_frames=1))
    cell = TwinCell(cfg, seed=0)
    renders = 0
    try:
        cell.scene.reset(10, np.random.default_rng(0))
        c = cell.controller
        c.sent_log = deque(maxlen=int(rate * seconds * 4))
        with rtde.RTDEClient("127.0.0.1", c.rtde_port, history=int(rate * seconds * 4),
                             rt_priority=cell.real_cfg.rtde_rt_priority) as cl:
            cl.setup_outputs(rtde.DEFAULT_OUTPUTS, rate)
            cl.start()
            cl.wait_for_state(0, timeout=2.0)
            if render:
                cell.camera.connect()
            cl.history.clear()
            c.sent_log.clear()
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                if render:
                    cell.camera.read()
                    renders += 1
                else:
                    time.sleep(0.05)
            wall = time.monotonic() - t0
            cl.pause()
            hist = np.array(list(cl.history))
            sent = np.array(list(c.sent_log))
            realtime = (c.realtime, cl.realtime)
    finally:
        cell.close()
    ts, rx = hist[:, 0], hist[:, 1]
    late = late_packages(ts, rx, 1.0 / rate, time_scale)
    sent_late = late_when_sent(ts, late, sent, 1.0 / rate, time_scale)
    lag = 1.0 - (ts[-1] - ts[0]) / time_scale / (rx[-1] - rx[0])
    return {"packages": float(len(ts)), "late": float(late.sum()),
            "late_when_sent": float(sent_late.sum()),
            "longest_gap_ms": 1000.0 * longest_gap(rx),
            "late_pct": 100.0 * float(late.mean()), "renders_per_s": renders / wall,
            "clock_lag_pct": 100.0 * lag, "controller_realtime": float(realtime[0]),
            "receiver_realtime": float(realtime[1])}


def _granted(flag: float) -> str:
    return "granted" if flag else "not granted"


def _failed(name: str, exc: Exception) -> Measurement:
    return Measurement(SUITE, name, float("nan"), "", "", False, f"failed: {exc!r}")


def run(quick: bool = False) -> list[Measurement]:
    actions = 2 if quick else 10
    rows: list[Measurement] = []
    for label, robot in (("sim", ["robot=sim"]),
                         ("twin, time_scale 1", ["robot=twin", "robot.time_scale=1", UNLOCK]),
                         ("twin, time_scale 4", ["robot=twin", "robot.time_scale=4", UNLOCK])):
        name = f"one evaluation run, {label}"
        try:
            secs, n, faults = eval_run_seconds(robot, actions)
        except Exception as exc:  # one failed measurement is a row; the others still run
            rows.append(_failed(name, exc))
            continue
        rows.append(Measurement(SUITE, name, secs, "s",
                                note=f"{SCENARIO}, seed 0, {n} actions (at most {actions}, "
                                     f"{faults} faulted), {secs / max(n, 1):.1f} s per action, "
                                     "online learning on"))
    seconds = 3.0 if quick else 10.0
    for rate in RATES:
        for render in (True, False):
            what = "rendering back to back" if render else "camera idle"
            name = f"late RTDE packages at {rate:g} Hz, {what}"
            try:
                s = stream_while_rendering(rate, seconds, render)
            except Exception as exc:
                rows.append(_failed(name, exc))
                continue
            note = (f"{int(s['late'])} of {int(s['packages'])} packages in {seconds:g} s "
                    f"({int(s['late_when_sent'])} of them sent late by the controller, the "
                    "others late in the receiver), "
                    f"longest gap {s['longest_gap_ms']:.1f} ms; controller clock "
                    f"{s['clock_lag_pct']:.1f} % behind wall time"
                    + (f"; {s['renders_per_s']:.1f} renders/s" if render else "")
                    + f"; SCHED_FIFO controller {_granted(s['controller_realtime'])}, "
                      f"receiver {_granted(s['receiver_realtime'])}")
            rows.append(at_most(SUITE, name, s["late_pct"], "%", LATE_TARGET, note) if render
                        else Measurement(SUITE, name, s["late_pct"], "%", note=note))
    return rows
