"""Configuration of the digital twin (hydra group ``robot=twin``, ``conf/robot/twin.yaml``).

The twin is a fake UR controller on loopback whose plant is the MuJoCo cell, driven by the real
adapters: so its config is the controller's own keys, ``sim`` (the cell: a
:class:`~pushgrasp.hal.sim.config.SimConfig`) and ``real`` (the adapters: a
:class:`~pushgrasp.hal.real.config.RealConfig`). Choices:

- ``controller_rate`` 500 Hz (an e-Series; 125 for a CB3). The RTDE stream, the URScript clock
  and the physics (``1/rate`` is a whole number of ``sim.physics.timestep``) all follow it.
- ``time_scale`` 1: the controller's clock runs at wall time, as a robot's does; above 1 it runs
  that many times faster, RTDE timestamps and URScript timing together. The adapters' wait after
  a protective stop (``real.protective_stop_wait``, UR's 5 s) and the RG2's waits
  (``real.gripper.timeout``, ``settle_time``) are controller time, so they are divided by
  ``time_scale``.
- ``force_limit`` 150 N: a contact force on the RG2 above it raises a protective stop, as a UR
  does past its force limit (150 N is the e-Series default of the "normal" safety preset).
- ``realtime_priority`` 20 and ``real.rtde_rt_priority`` 10: the controller's loop and the
  adapters' RTDE receiver run under ``SCHED_FIFO`` where the OS allows it
  (``hal.real.realtime``; elsewhere: ordinary scheduling), so MuJoCo's renders on the same CPU
  do not make the controller's ticks or their reception late; 0 turns either off.
- ``switch_interval`` 0.0005 s: while a twin is open, Python's thread switch interval
  (``sys.setswitchinterval``, 0.005 s by default, longer than a 500 Hz period) is at most this,
  so the controller's and the receiver's threads get the interpreter back within a period; the
  previous value returns when the last twin closes.
- Ports 0: OS-chosen loopback ports (a fixed port in use is one line naming it). The adapters'
  ``real.host`` and ports are set to the twin's.
- ``real.camera.pose_file`` "": the camera adapter reports the twin's true camera pose; point
  it at the file ``pushgrasp-calibrate robot=twin`` wrote to use the calibrated one. Its
  ``warmup_frames`` 1: the renders need no auto-exposure to settle (a D435's 30 do). Its
  ``timeout_ms`` counts the twin's time, like UR's 5 s.
- ``contact_stop_force`` 0 N (off): the guarded descents' stop, under the one name it has on
  every backend (``robot.contact_stop_force``, as on ``robot=sim`` and ``robot=real``); the
  twin hands it to the adapters (``real.contact_stop_force``), and refuses that spelling and
  the idle ``sim.contact_stop_force`` with a line naming this one.
- ``confirm_unlock`` false: the operator's confirmation for unlocking a protective stop is asked
  on the terminal, as on the real robot; true gives it by flag (only the twin accepts that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pushgrasp.hal.real.config import CameraConfig, RealConfig
from pushgrasp.hal.real.realtime import check_priority
from pushgrasp.hal.sim.config import SimConfig
from pushgrasp.hal.subconfig import as_subconfig

CONTROLLER_RATES = (500.0, 125.0)


@dataclass
class TwinConfig:
    """Everything ``TwinCell`` needs; hydra group ``robot=twin``."""

    backend: str = "twin"
    controller_rate: float = 500.0  # Hz: 500 (e-Series) or 125 (CB3)
    time_scale: float = 1.0  # controller seconds per wall second
    force_limit: float = 150.0  # N on the RG2: protective stop above it
    rtde_port: int = 0  # 0: OS-chosen
    script_port: int = 0
    dashboard_port: int = 0
    confirm_unlock: bool = False  # true: unlock protective stops without asking (twin only)
    contact_stop_force: float = 0.0  # N: guarded descents stop above it (0: off); all backends
    realtime_priority: int = 20  # SCHED_FIFO priority of the controller's loop (0: ordinary)
    switch_interval: float = 0.0005  # s: Python's thread switch interval at most this
    sim: SimConfig = field(default_factory=SimConfig)
    real: RealConfig = field(default_factory=lambda: RealConfig(
        host="127.0.0.1", rtde_rt_priority=10,
        camera=CameraConfig(pose_file="", warmup_frames=1)))

    def __post_init__(self) -> None:
        validate(self)


def validate(cfg: TwinConfig) -> None:
    """Raise ``ValueError`` naming the first bad value and how to fix it."""
    cfg.sim = as_subconfig(SimConfig, cfg.sim)
    cfg.real = as_subconfig(RealConfig, cfg.real)
    if cfg.backend != "twin":
        raise ValueError(f"robot.backend={cfg.backend!r}; the twin's config says 'twin'")
    if float(cfg.controller_rate) not in CONTROLLER_RATES:
        raise ValueError(f"robot.controller_rate={cfg.controller_rate}: choose 500 (e-Series) "
                         "or 125 (CB3) Hz")
    if not (math.isfinite(cfg.time_scale) and cfg.time_scale > 0):
        raise ValueError(f"robot.time_scale={cfg.time_scale} must be > 0 (1: wall time)")
    check_priority(cfg.realtime_priority, "robot.realtime_priority")
    if not (math.isfinite(cfg.switch_interval) and cfg.switch_interval > 0):
        raise ValueError(f"robot.switch_interval={cfg.switch_interval} must be > 0 s "
                         "(Python's default: 0.005)")
    if not cfg.force_limit > 0:
        raise ValueError(f"robot.force_limit={cfg.force_limit} must be > 0 N")
    for name in ("rtde_port", "script_port", "dashboard_port"):
        port = getattr(cfg, name)
        if not 0 <= port <= 65535:
            raise ValueError(f"robot.{name}={port} is not a TCP port (0: OS-chosen)")
    for inner in ("real", "sim"):
        if getattr(cfg, inner).contact_stop_force not in (0.0, cfg.contact_stop_force):
            raise ValueError(f"robot.{inner}.contact_stop_force is not the twin's key: set "
                             "robot.contact_stop_force (one name on every backend)")
    if not (math.isfinite(cfg.contact_stop_force) and cfg.contact_stop_force >= 0):
        raise ValueError(f"robot.contact_stop_force={cfg.contact_stop_force} must be >= 0 N "
                         "(0: off)")
    cfg.real.contact_stop_force = float(cfg.contact_stop_force)  # the adapters' guarded stop
    if cfg.real.dry_run:
        raise ValueError("robot.real.dry_run=true sends nothing, so the twin would never move; "
                         "leave it false on robot=twin")
