"""``pushgrasp-bench suite=learning``: the learner's speed and memory against the project's targets.

Rows (both presets, 224 x 224 heightmaps, 36 rotations, both networks):

- the CPU (model name) and its probes (``learning.device``), torch's thread count and the load;
- action selection (online forward of both nets + argmax, eq. 40) in fp32 and bf16, NCHW and
  channels-last; the target applies to the configuration ``auto`` picks, and a row says how far
  that choice is from the fastest variant measured;
- paper preset: the ratio of selection to four plain torchvision DenseNet-121 ``features``
  passes (eval mode, stride 32 as shipped) over the same 36 canvases at the same precision and
  layout, both timed in the same run, alternately (target <= 1.5 x);
- one training update (forward/backward of the executed rotations only, for 1 new + 1 replayed
  transition, one of them a grasp trained at theta and theta + 180 deg, then an SGD step), and
  the label's future term (one target-network forward over s', eq. 34), reported apart;
- the VPG-style baseline (batch 1, fp32, a Python loop over the 36 rotations) beside ours as a
  ratio. For the paper preset the baseline is VPG's own layout (heightmap upscaled 2x and padded
  to 640 x 640, four DenseNet-121 at stride 32), timed on ``vpg_rotations`` rotations and
  extrapolated to 36 (labelled so); for the light preset it is the light network looped;
- peak memory (RSS) of a training process holding 3,000 transitions in replay that runs
  iterations and writes a checkpoint (a fresh subprocess, so nothing else is counted), and the
  same process's iterations broken down (sim, perception, select, label, update: the trainer's
  log fields) after one untimed warm-up iteration; for the paper preset also the iteration with
  ``agent.future_value=double`` (the shipped recipe's labels), where the next selection reuses
  the online maps of s' that the label computed, so an iteration runs one full network pass
  fewer. Its workcell is the synthetic one
  (``learning.synthetic``; ``suite=sim`` times the MuJoCo primitives), and its replayed labels
  are stale, as after every target sync of a long run.

Targets: selection and iteration targets depend on the CPU: with AMX, selection <= 2 s and an
iteration <= 6 s; without, fp32 selection <= 6 s and an iteration <= 12 s (the AVX2 figures also
apply to a CPU with AVX-512 BF16 but no AMX); light preset: selection <= 0.3 s, update <= 0.3 s,
iteration <= 0.5 s on any CPU.

``quick=true`` times each figure once (after one warm-up for the cheap ones), skips the paper
preset's other variants, label timing and memory run, and extrapolates VPG from one
rotation. Timings on a shared CPU vary with the load of other processes (OpenMP
threads wait for a preempted sibling): each row notes the load average at the start.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from pushgrasp.bench.measurement import Measurement, at_most, seconds_per_call
from pushgrasp.learning.agent import Agent
from pushgrasp.learning.config import (
    AgentConfig,
    LearningConfig,
    ModelConfig,
    ReplayConfig,
    TrainerConfig,
    light_model,
)
from pushgrasp.learning.device import cpu_probes, resolve_channels_last, resolve_precision
from pushgrasp.learning.synthetic import SyntheticWorkcell

SUITE = "learning"
TARGETS = {"paper": (3.0, 3.0), "light": (0.3, 0.3)}  # (selection s, update s)
PAPER_SELECTION = {True: 2.0, False: 6.0}  # s, by AMX present
PAPER_ITERATION = {True: 6.0, False: 12.0}  # s, by AMX present
LIGHT_ITERATION = 0.5  # s
DENSENET_RATIO = 1.5  # paper selection / four plain DenseNet-121 passes
PHASES = ("sim", "perception", "select", "label", "update")
MEMORY_LIMIT_GIB = 4.0


def presets() -> dict[str, ModelConfig]:
    return {"paper": ModelConfig(), "light": light_model()}


def _scene(seed: int = 0):
    return SyntheticWorkcell(size=224, n_objects=10, seed=seed).observe()


def _variant(cfg: ModelConfig, precision: str, channels_last: str) -> ModelConfig:
    return dataclasses.replace(cfg, precision=precision, channels_last=channels_last)


def _time(fn, quick: bool, slow: bool) -> float:
    """Median after one warm-up call (the first call of a new shape pays oneDNN's kernel
    creation and first-touch memory: 5x a later call for DenseNet-121 at batch 36)."""
    if quick or slow:
        return seconds_per_call(fn, repeat=1 if quick else 2, warmup=1)
    return seconds_per_call(fn, repeat=5, warmup=1)


def selection_seconds(cfg: ModelConfig, quick: bool, slow: bool) -> float:
    agent = Agent(cfg, AgentConfig())
    hm = _scene()
    rng = np.random.default_rng(0)
    return _time(lambda: agent.select(hm.color, hm.height, 0, rng, explore=False), quick, slow)


def selection_and_plain_seconds(cfg: ModelConfig, repeat: int) -> tuple[float, float]:
    """(paper selection, four plain torchvision DenseNet-121 ``features`` passes over the same
    36 canvases, same autocast precision and layout), medians of alternate calls after a
    warm-up of each."""
    import torchvision

    agent = Agent(cfg, AgentConfig())
    hm = _scene()
    rng = np.random.default_rng(0)
    net = agent.online.push
    with torch.no_grad():
        canvases = net.rotate_in(agent.inputs(hm.color, hm.height),
                                 torch.arange(cfg.num_rotations))
    fmt = torch.channels_last if agent.channels_last else torch.contiguous_format
    color = canvases[:, :3].contiguous(memory_format=fmt)
    depth = canvases[:, 3:4].expand(-1, 3, -1, -1).contiguous(memory_format=fmt)
    torch.manual_seed(0)
    # device and layout in two calls: torch's typed overloads of Module.to take one or the other
    plain = [torchvision.models.densenet121(weights=None).features.eval().to(agent.device)
             .to(memory_format=fmt) for _ in range(4)]

    def plain_passes() -> None:
        with torch.no_grad(), agent._autocast():
            for i, trunk in enumerate(plain):
                trunk(color if i % 2 == 0 else depth)

    def ours() -> None:
        agent.select(hm.color, hm.height, 0, rng, explore=False)

    ours()
    plain_passes()
    t_ours, t_plain = [], []
    for _ in range(repeat):
        for fn, out in ((ours, t_ours), (plain_passes, t_plain)):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    return float(np.median(t_ours)), float(np.median(t_plain))


def update_seconds(cfg: ModelConfig, quick: bool, label: bool = True
                   ) -> tuple[float, float | None]:
    """(one SGD update on 1 new + 1 replayed transition, one label's target forward or None)."""
    agent = Agent(cfg, AgentConfig())
    a, b = _scene(0), _scene(1)
    colors, heights = np.stack([a.color, b.color]), np.stack([a.height, b.height])
    args = (colors, heights, [1, 0], [4, 30], [100, 50], [120, 60], [1.0, 0.25])
    t_update = seconds_per_call(lambda: agent.learn(*args), repeat=1 if quick else 3,
                                warmup=1)
    if not label:
        return t_update, None
    t_label = seconds_per_call(lambda: agent.next_values(b.color, b.height), repeat=1, warmup=0)
    return t_update, t_label


class _VPGNet(nn.Module):
    """VPG's layout: one primitive's colour and depth DenseNet-121 (stride 32) and its head."""

    def __init__(self) -> None:
        super().__init__()
        import torchvision

        self.color = torchvision.models.densenet121(weights=None).features
        self.depth = torchvision.models.densenet121(weights=None).features
        self.head = nn.Sequential(nn.BatchNorm2d(2048), nn.ReLU(), nn.Conv2d(2048, 64, 1),
                                  nn.BatchNorm2d(64), nn.ReLU(), nn.Conv2d(64, 1, 1))

    def forward(self, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return self.head(torch.cat([self.color(color), self.depth(depth)], 1))


def _vpg_rotation(nets: list[_VPGNet], x: torch.Tensor, r: int) -> list[torch.Tensor]:
    """One rotation of VPG's loop: rotate the 640 x 640 input, four trunks, rotate back, 16x up."""
    th = torch.tensor(r * 2 * np.pi / 36)
    c, s = torch.cos(th), torch.sin(th)
    m = torch.stack([torch.stack([c, -s, torch.zeros(())]), torch.stack([s, c, torch.zeros(())])])
    grid = F.affine_grid(m[None], list(x.shape), align_corners=False)
    xr = F.grid_sample(x, grid, align_corners=False)
    out = []
    for net in nets:
        q = net(xr[:, :3], xr[:, 3:4].expand(-1, 3, -1, -1))
        grid_b = F.affine_grid(torch.cat([m[:, :2].T, m[:, 2:]], 1)[None], list(q.shape),
                               align_corners=False)
        out.append(F.interpolate(F.grid_sample(q, grid_b, align_corners=False), scale_factor=16,
                                 mode="bilinear", align_corners=False))
    return out


def vpg_paper_seconds(rotations: int) -> float:
    """VPG's loop (batch 1, fp32) timed on ``rotations`` rotations, extrapolated to 36."""
    torch.manual_seed(0)
    nets = [_VPGNet().eval(), _VPGNet().eval()]
    x = torch.zeros(1, 4, 640, 640)
    x[:, :, 96:544, 96:544] = torch.randn(1, 4, 448, 448)  # 2x-upscaled heightmap, padded
    with torch.no_grad():
        t0 = time.perf_counter()
        for r in range(rotations):
            _vpg_rotation(nets, x, r)
        return (time.perf_counter() - t0) / rotations * 36


def vpg_light_seconds(cfg: ModelConfig, quick: bool) -> float:
    """Our light network, but at batch 1 in a Python loop over the 36 rotations (fp32)."""
    agent = Agent(_variant(cfg, "fp32", "off"), AgentConfig())
    hm = _scene()
    x = agent.inputs(hm.color, hm.height)

    def loop() -> None:
        with torch.no_grad():
            for net in (agent.online.push, agent.online.grasp):
                for r in range(36):
                    net(x, torch.tensor([r]))

    return seconds_per_call(loop, repeat=1 if quick else 3, warmup=1)


def memory_run(preset: str, transitions: int, iterations: int, warmup: int = 1,
               future_value: str = "target_max") -> dict:
    """Fill replay with ``transitions`` chained synthetic transitions, train ``warmup`` untimed
    and ``iterations`` timed iterations, write a checkpoint; report peak RSS and the mean
    seconds per phase of the timed iterations. Run in a fresh process (see ``run``).
    ``future_value``: the label's future term (``agent.future_value``)."""
    import resource

    cfg = presets()[preset]
    with tempfile.TemporaryDirectory() as d:
        lc = LearningConfig(model=cfg, agent=AgentConfig(future_value=future_value),
                            replay=ReplayConfig(capacity=10000),
                            trainer=TrainerConfig(iterations=transitions + iterations, run_dir=d,
                                                  checkpoint_every=10**9))
        wc = SyntheticWorkcell(size=224, n_objects=10, seed=0)
        trainer = Trainer_(lc, wc)
        rng = np.random.default_rng(0)
        s = wc.observe()
        from pushgrasp.workcell import Action

        for _ in range(transitions):
            a = Action(str(rng.choice(["push", "grasp"])), int(rng.integers(36)),
                       int(rng.integers(224)), int(rng.integers(224)), 0.0)
            out = wc.execute(a, s)
            s2 = wc.observe()
            reset = wc.needs_reset() is not None
            # double: a real run stores the online argmax at s' with each transition (any
            # action costs the replayed label the same single target rotation)
            nxt = np.array([int(rng.integers(2)), *rng.integers([36, 224, 224])], np.int64) \
                if future_value == "double" else None
            trainer.replay.add(s.color, s.height, a.primitive, a.rotation, a.row, a.col,
                               float(out.grasp_success), s2.color, s2.height, reset,
                               next_action=nxt)
            if reset:
                wc.reset()
                s2 = wc.observe()
            s = s2
        trainer.iteration = transitions
        for _ in range(warmup):
            trainer.step()
        t0 = time.perf_counter()
        rows = [trainer.step() for _ in range(iterations)]
        t_iter = (time.perf_counter() - t0) / max(iterations, 1)
        phases = {k: float(np.mean([r[f"seconds_{k}"] for r in rows])) if rows else 0.0
                  for k in PHASES}
        trainer.checkpoint()
        size = os.path.getsize(trainer.checkpoint_path)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"rss_bytes": rss, "replay": len(trainer.replay), "iteration_s": t_iter,
            "checkpoint_bytes": size, "phases": phases}


def Trainer_(lc, wc):  # noqa: N802 - imported late: trainer imports perception
    from pushgrasp.learning.trainer import Trainer

    return Trainer(lc, wc)


def _memory_subprocess(preset: str, transitions: int, iterations: int,
                       future_value: str = "target_max") -> dict:
    code = (f"import json; from pushgrasp.bench.learning import memory_run; "
            f"print('RESULT', json.dumps(memory_run({preset!r}, {transitions}, {iterations}, "
            f"future_value={future_value!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=1800)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"memory run failed: {out.stderr[-2000:]}")


def run(quick: bool = False) -> list[Measurement]:
    rows: list[Measurement] = []
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    probes = cpu_probes()
    amx = probes.amx_tile and device.type == "cpu"
    contention = f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    rows.append(Measurement(SUITE, f"CPU: {probes.model}", probes.cores, "CPUs",
                            note=f"{probes.summary()}; torch {torch.__version__}, "
                            f"{torch.get_num_threads()} threads, load {os.getloadavg()[0]:.1f}"))
    for name, cfg in presets().items():
        sel_target, upd_target = TARGETS[name]
        slow = name == "paper" and device.type == "cpu"
        if slow:
            sel_target = PAPER_SELECTION[amx]
        auto_prec = "bf16" if resolve_precision(cfg.precision, device) else "fp32"
        auto_cl = "on" if resolve_channels_last(cfg.channels_last, device, cfg.precision,
                                                    cfg.trunk) \
            else "off"
        variants = [(auto_prec, auto_cl)]
        if not slow or not quick:
            for v in (("fp32", "off"), ("fp32", "on"), ("bf16", "off"), ("bf16", "on")):
                if v not in variants:
                    variants.append(v)
        times: dict[tuple[str, str], float] = {}
        for prec, cl in variants:
            vcfg = _variant(cfg, prec, cl)
            auto = (prec, cl) == (auto_prec, auto_cl)
            t_plain = None
            if name == "paper":
                t, t_plain = selection_and_plain_seconds(vcfg, 1 if quick else 3)
            else:
                t = selection_seconds(vcfg, quick, slow)
            times[(prec, cl)] = t
            label = f"{name}: action selection ({prec}, channels-last {cl})"
            if auto:
                rows.append(at_most(SUITE, label + " [auto]", t, "s", sel_target, contention))
            elif slow and not amx and (prec, cl) == ("fp32", "off"):
                rows.append(at_most(SUITE, label, t, "s", PAPER_SELECTION[False]))
            else:
                rows.append(Measurement(SUITE, label, t, "s"))
            if t_plain is not None:
                ratio = f"{name}: selection / 4 plain DenseNet-121 ({prec}, channels-last {cl})"
                note = f"4 plain features passes {t_plain:.2f} s, same 36 canvases, same run"
                rows.append(at_most(SUITE, ratio + (" [auto]" if auto else ""), t / t_plain, "x",
                                    DENSENET_RATIO, note))
        if len(times) > 1:
            best = min(times, key=times.__getitem__)
            rows.append(at_most(SUITE, f"{name}: auto choice / fastest variant measured",
                                times[(auto_prec, auto_cl)] / times[best], "x", 1.1,
                                f"fastest: {best[0]}, channels-last {best[1]}"))
        t_upd, t_label = update_seconds(_variant(cfg, auto_prec, auto_cl), quick,
                                        label=not (quick and slow))
        rows.append(at_most(SUITE, f"{name}: one training update ({auto_prec}, channels-last "
                            f"{auto_cl})", t_upd, "s", upd_target,
                            "1 new + 1 replayed transition, executed rotations only"))
        if t_label is not None:  # (quick: skipped for the paper preset; it costs a selection)
            rows.append(Measurement(SUITE, f"{name}: label future term (target forward on s')",
                                    t_label, "s", note="once per new transition; replayed labels "
                                    "are cached until the next target sync"))
        if name == "paper":
            k = 1 if quick else 2
            vpg = vpg_paper_seconds(k)
            note = f"VPG layout (640x640, 4 DenseNet-121), {k} rotation(s) timed x 36/{k}"
        else:
            vpg = vpg_light_seconds(cfg, quick)
            note = "light net at batch 1, Python loop over 36 rotations"
        rows.append(Measurement(SUITE, f"{name}: VPG-style baseline selection (extrapolated)"
                                if name == "paper" else f"{name}: VPG-style baseline selection",
                                vpg, "s", note=note))
        ours = times[(auto_prec, auto_cl)]
        if ours:
            rows.append(Measurement(SUITE, f"{name}: speed-up over VPG-style baseline",
                                    vpg / ours, "x"))
        if not (quick and slow):
            iters = 2 if slow else 5
            mem = _memory_subprocess(name, 3000, iters)
            gib = mem["rss_bytes"] / 2**30
            rows.append(at_most(SUITE, f"{name}: peak RSS, 3000 transitions in replay", gib,
                                "GiB", MEMORY_LIMIT_GIB,
                                f"{iters + 1} iteration(s) + checkpoint of "
                                f"{mem['checkpoint_bytes'] / 2**20:.0f} MiB"))
            limit = PAPER_ITERATION[amx] if name == "paper" else LIGHT_ITERATION
            rows.append(at_most(SUITE, f"{name}: one training iteration (synthetic cell)",
                                mem["iteration_s"], "s", limit, f"mean of {iters} after a "
                                "warm-up; select, execute, label, update"))
            for phase in PHASES:
                rows.append(Measurement(SUITE, f"{name}: iteration breakdown: {phase}",
                                        mem["phases"][phase], "s",
                                        note="synthetic workcell" if phase == "sim" else ""))
            if name == "paper":  # the shipped recipe's labels: one network pass fewer
                dbl = _memory_subprocess(name, 3000, iters, future_value="double")
                rows.append(at_most(SUITE, f"{name}: one training iteration, "
                                    "agent.future_value=double", dbl["iteration_s"], "s", limit,
                                    "the next selection reuses the online maps of s'; select "
                                    f"{dbl['phases']['select']:.2f} s, label "
                                    f"{dbl['phases']['label']:.2f} s, update "
                                    f"{dbl['phases']['update']:.2f} s"))
    return rows


if __name__ == "__main__":
    from pushgrasp.bench.measurement import format_table

    print(format_table(run(quick="--quick" in sys.argv)))
