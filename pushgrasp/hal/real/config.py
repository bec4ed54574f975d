"""Configuration of the real cell (hydra group ``robot=real``, ``conf/robot/real.yaml``).

The dataclasses mirror ``pushgrasp/conf/robot/real.yaml`` field for field. Choices where the
paper and the UR manuals leave it open:

- ``rtde_frequency`` 125 Hz (the CB3 maximum; an e-Series streams 500 Hz).
- Trajectories are sent as one generated URScript program of ``servoj`` lines at
  ``servo_rate`` (125 Hz by default; ``execute_mode: movej`` sends blended ``movej`` waypoints).
- Speed caps default to the UR5 joint limit (pi rad/s), 40 rad/s^2 and a tool-point speed of
  2.5 m/s: above what ``control`` plans with its defaults (pi rad/s and 20 rad/s^2 free
  moves; the peaks of its straight lines are in docs/PERFORMANCE_NOTES.md), so the caps catch
  mistakes, not normal motion. Lower them, together with the primitives' speeds, on a real cell
  while trying things out.
- The safe box bounds ``tool0`` and the RG2 fingertip point (``tool_points``, tool0 frame) in
  the base frame; the default keeps the tool above the table (z >= -0.01 m) within reach.
- The RG2 width in ``tool_io`` mode is read from ``tool_analog_input0`` (the tool's first analog
  input, which UR's old IO numbering, and VPG, call "analog input 2") and mapped linearly from
  volts to metres; in ``urcap`` mode each script writes ``rg_get_width()`` (mm) to an output
  float register that is read back over RTDE.
- ``speed_fraction`` < 1 claims the RTDE speed-slider inputs at connect (a slow first run on a
  real cell without touching the planner); at 1.0 no input field is claimed, so another RTDE
  client (e.g. a ROS driver) may hold them.
- After a protective stop, ``UR5Arm.recover_protective_stop`` asks the operator before it
  unlocks over the dashboard server and waits ``protective_stop_wait`` (UR's 5 s) after the
  stop first; nothing unlocks a stop without that confirmation.
- Every program starts by writing ``-token`` and ends by writing ``+token`` to the output
  integer register ``done_register``: the RTDE stream then says unambiguously that this program
  started and that it ran to its end.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pushgrasp.hal.real.realtime import check_priority
from pushgrasp.hal.subconfig import as_subconfig

GRIPPER_MODES = ("urcap", "tool_io")
EXECUTE_MODES = ("servoj", "movej")


@dataclass
class SafeBoxConfig:
    """Axis-aligned box in the base frame (m) that every tool point must stay inside."""

    x_min: float = -0.90
    x_max: float = 0.10
    y_min: float = -0.60
    y_max: float = 0.60
    z_min: float = -0.01
    z_max: float = 0.90


@dataclass
class WorkspaceConfig:
    """The tabletop workspace in the robot base frame (fields of ``pushgrasp.workspace.
    Workspace``; default: the same box as the simulation)."""

    x_min: float = -0.724
    x_max: float = -0.276
    y_min: float = -0.224
    y_max: float = 0.224
    z_table: float = 0.0
    z_max: float = 0.30
    resolution: float = 0.002


@dataclass
class SafetyConfig:
    safe_box: SafeBoxConfig = field(default_factory=SafeBoxConfig)
    #: Points in the tool0 frame (m) checked against the safe box: the flange and the RG2
    #: fingertip ends (0.20 m out along tool z, as ``primitives.tcp_offset``).
    tool_points: list[list[float]] = field(
        default_factory=lambda: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.20]]
    )
    max_joint_velocity: float = 3.15  # rad/s, per joint (UR5 limit pi, plus rounding)
    max_joint_acceleration: float = 40.0  # rad/s^2, per joint
    max_tcp_velocity: float = 2.5  # m/s, of any tool point
    #: Largest allowed gap (rad) between the measured joints and a trajectory's first sample.
    start_tolerance: float = 0.05


@dataclass
class GripperConfig:
    mode: str = "tool_io"  # "urcap" (rg_grip script call) or "tool_io" (tool digital output)
    force: float = 20.0  # N, default closing force (urcap mode; tool_io uses the preset force)
    closed_width: float = 0.005  # m; widths above this after closing mean an object is held
    timeout: float = 3.0  # s, for one open/close to finish
    settle_time: float = 0.15  # s the width must stay unchanged to count as finished
    settle_tolerance: float = 0.0005  # m
    tool_output: int = 0  # tool digital output that closes the RG2 (tool_io)
    close_level: bool = True  # output level that closes (tool_io)
    width_field: str = "tool_analog_input0"  # RTDE field carrying the width voltage (tool_io)
    volts_closed: float = 0.0  # analog voltage at width 0 (tool_io)
    volts_open: float = 3.7  # analog voltage at max_width (tool_io)
    max_width: float = 0.110  # m, RG2 stroke
    urcap_width_register: int = 23  # output float register written with the width (urcap)
    urcap_width_expression: str = "rg_get_width()"  # URScript giving the width in mm (urcap)


@dataclass
class CameraConfig:
    serial: str = ""  # RealSense serial number; "" = the only connected camera
    width: int = 640
    height: int = 480
    fps: int = 30
    pose_file: str = "camera_pose.json"  # T_base_cam + depth_scale from pushgrasp-calibrate
    warmup_frames: int = 30  # frames dropped after start so auto-exposure settles
    timeout_ms: int = 2000  # wait for one frame
    max_depth: float = 2.0  # m; farther depth readings become 0 (unknown)


@dataclass
class RealConfig:
    """Everything the real cell needs; hydra group ``robot=real``."""

    backend: str = "real"
    host: str = "192.168.1.100"
    rtde_port: int = 30004
    script_port: int = 30002  # secondary interface (URScript text)
    dashboard_port: int = 29999  # dashboard server (power, brakes, protective-stop recovery)
    rtde_frequency: float = 125.0  # Hz
    #: SCHED_FIFO priority (1-99) of the RTDE receive thread where the OS allows it, as
    #: ur_rtde's ``rt_priority``; 0: ordinary scheduling (see ``hal.real.realtime``)
    rtde_rt_priority: int = 0
    connect_timeout: float = 2.0  # s
    reply_timeout: float = 1.0  # s, for every RTDE request
    state_timeout: float = 0.5  # s without a fresh state -> HardwareTimeout
    execute_mode: str = "servoj"  # "servoj" | "movej"
    servo_rate: float = 125.0  # Hz, servoj sample rate
    servo_lookahead: float = 0.1  # s, servoj lookahead_time (0.03-0.2)
    servo_gain: float = 300.0  # servoj gain (100-2000)
    movej_waypoint_dt: float = 0.1  # s between movej waypoints (execute_mode=movej)
    movej_blend: float = 0.01  # m, blend radius between movej waypoints
    joint_tolerance: float = 0.01  # rad; target reached when every joint is this close
    still_velocity: float = 0.02  # rad/s; joints still when every |qd| is below this
    start_timeout: float = 2.0  # s for the controller to start a program
    settle_timeout: float = 2.0  # s after the nominal duration before a motion times out
    stop_deceleration: float = 3.0  # rad/s^2 for stopj
    #: N: a motion run with ``stop_on_contact`` (the primitives' descents) is stopped (stopj)
    #: when the controller's TCP force estimate, zeroed as the motion starts, exceeds this;
    #: 0: off, guarded motions run as ordinary ones (the simulation takes the same key,
    #: ``robot.contact_stop_force``, at its gripper's contact force)
    contact_stop_force: float = 0.0
    #: Output integer register each program sets to -token first and +token last, so start and
    #: completion are seen in the RTDE stream (a program that stops between was aborted).
    done_register: int = 23
    dry_run: bool = False  # log the URScript instead of sending it
    #: Speed slider (0, 1] set over an RTDE input recipe at connect; 1.0 leaves the slider
    #: alone (no input fields claimed). Motion timeouts stretch by 1 / speed_fraction.
    speed_fraction: float = 1.0
    #: s after a protective stop before it may be unlocked (UR's rule: 5 s; the controller
    #: refuses earlier unlocks, which recovery retries until ``recovery_timeout``).
    protective_stop_wait: float = 5.0
    recovery_timeout: float = 20.0  # s for the whole protective-stop recovery
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)

    def __post_init__(self) -> None:
        validate(self)


def validate(cfg: RealConfig) -> None:
    """Raise ``ValueError`` naming the first bad value and its allowed range."""

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"robot.{what}")

    cfg.workspace = as_subconfig(WorkspaceConfig, cfg.workspace)
    cfg.safety = as_subconfig(SafetyConfig, cfg.safety)
    if not isinstance(cfg.safety.safe_box, SafeBoxConfig):
        cfg.safety.safe_box = as_subconfig(SafeBoxConfig, cfg.safety.safe_box)
    cfg.gripper = as_subconfig(GripperConfig, cfg.gripper)
    cfg.camera = as_subconfig(CameraConfig, cfg.camera)
    need(cfg.backend == "real", f"backend={cfg.backend!r}; the real cell's config says 'real'")
    need(cfg.execute_mode in EXECUTE_MODES,
         f"execute_mode={cfg.execute_mode!r}; choose one of {EXECUTE_MODES}")
    g = cfg.gripper
    need(g.mode in GRIPPER_MODES, f"gripper.mode={g.mode!r}; choose one of {GRIPPER_MODES}")
    need(g.volts_open != g.volts_closed, "gripper.volts_open must differ from volts_closed")
    need(0 <= g.closed_width < g.max_width, "gripper.closed_width must be in [0, max_width)")
    need(g.tool_output in (0, 1), f"gripper.tool_output={g.tool_output}; the UR tool has 0, 1")
    need(0 <= g.urcap_width_register <= 23 and 0 <= cfg.done_register <= 23,
         "gripper.urcap_width_register and done_register must be general-purpose output "
         "registers 0..23")
    for name in ("rtde_frequency", "servo_rate", "reply_timeout", "state_timeout",
                 "connect_timeout", "joint_tolerance", "still_velocity", "stop_deceleration"):
        need(getattr(cfg, name) > 0, f"{name} must be > 0, got {getattr(cfg, name)}")
    for name in ("rtde_port", "script_port", "dashboard_port"):
        need(1 <= getattr(cfg, name) <= 65535, f"{name}={getattr(cfg, name)} is not a TCP port")
    check_priority(cfg.rtde_rt_priority, "robot.rtde_rt_priority")
    need(cfg.contact_stop_force >= 0,
         f"contact_stop_force={cfg.contact_stop_force} must be >= 0 N (0: off)")
    need(cfg.protective_stop_wait >= 0, "protective_stop_wait must be >= 0 s (UR: 5)")
    need(cfg.recovery_timeout > cfg.protective_stop_wait,
         f"recovery_timeout={cfg.recovery_timeout} must exceed protective_stop_wait")
    need(0 < cfg.speed_fraction <= 1, f"speed_fraction={cfg.speed_fraction} must be in (0, 1]")
    need(0.03 <= cfg.servo_lookahead <= 0.2,
         f"servo_lookahead={cfg.servo_lookahead} s outside URScript's [0.03, 0.2]")
    need(100 <= cfg.servo_gain <= 2000, f"servo_gain={cfg.servo_gain} outside [100, 2000]")
    s = cfg.safety
    b = s.safe_box
    need(b.x_max > b.x_min and b.y_max > b.y_min and b.z_max > b.z_min,
         f"safety.safe_box is empty: {b}")
    for name in ("max_joint_velocity", "max_joint_acceleration", "max_tcp_velocity",
                 "start_tolerance"):
        need(getattr(s, name) > 0, f"safety.{name} must be > 0")
    need(len(s.tool_points) > 0 and all(len(p) == 3 for p in s.tool_points),
         "safety.tool_points must be a non-empty list of [x, y, z] (m, tool0 frame)")
