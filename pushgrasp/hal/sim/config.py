"""Configuration of the simulated cell (hydra group ``robot=sim``, file ``conf/robot/sim.yaml``).

The fields mirror ``pushgrasp/conf/robot/sim.yaml`` exactly. Numbers follow the paper and the
hardware data sheets (UR5, OnRobot RG2, RealSense D435); where those are silent the value chosen
here is explained beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pushgrasp.hal.subconfig import as_subconfig


@dataclass
class PhysicsConfig:
    timestep: float = 0.002  # s; 500 Hz, the UR5 CB3 servo rate is 125 Hz, contacts want >= 500 Hz
    integrator: str = "implicitfast"  # euler is unstable with the stiff wrist servos
    cone: str = "pyramidal"  # elliptic (impratio 10) left blocks jittering at 0.1-0.4 m/s
    solver_iterations: int = 50
    ls_iterations: int = 10
    noslip_iterations: int = 0
    impratio: float = 10.0  # stiffer friction: blocks stop creeping (1.0 left them sliding at mm/s)
    tolerance: float = 1e-6  # solver tolerance; 1e-8 (MuJoCo's default) changed nothing visible
    sleep: bool = True  # MuJoCo island sleeping: objects at rest cost nothing until touched
    sleep_tolerance: float = 0.001  # m/s (and rad/s) below which an island may fall asleep


@dataclass
class ArmConfig:
    # "computed_torque": tau = M(q) (qdd_d + Kp e + Kd de) + C(q, qd) qd + G(q) (eq. 29 with the
    # simulator's own M, C, G); "pd_gravcomp": tau = Kp' e + Kd' de + G(q). Computed torque tracked
    # a 1 s move to 0.1 mm at the TCP, PD + gravity to 2.8 mm (tests/test_sim_arm.py, bench).
    controller: str = "computed_torque"
    kp: float = 3600.0  # 1/s^2: closed-loop natural frequency sqrt(kp) = 60 rad/s per joint
    kd: float = 120.0  # 1/s: critical damping 2 sqrt(kp)
    pd_kp: list[float] = field(
        default_factory=lambda: [3000.0, 3000.0, 2000.0, 500.0, 500.0, 200.0])  # N m / rad
    pd_kd: list[float] = field(
        default_factory=lambda: [150.0, 150.0, 100.0, 20.0, 20.0, 8.0])  # N m s / rad
    armature: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.5, 0.1, 0.1, 0.1])  # kg m^2
    damping: float = 0.0  # N m s / rad, viscous friction f_v of eq. 29 (compensated by the model)
    effort_limit: list[float] = field(
        default_factory=lambda: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0])  # N m (the URDF's)
    # rad: tool0 at (-0.15, -0.109, 0.45) m pointing down, jaw along base x, out of camera view
    home_q: list[float] = field(
        default_factory=lambda: [0.0, -2.379, 1.988, -1.18, -1.571, 1.571])
    settle_tolerance: float = 0.0002  # rad, max |q - q_final| accepted at the end (~0.15 mm TCP)
    settle_velocity: float = 0.01  # rad/s
    settle_timeout: float = 1.0  # s of simulated time after the trajectory before HardwareTimeout
    # rad: at the timeout, an arm at rest (speed <= settle_velocity) this close to its target is
    # accepted: a steady offset under a light load (a few N on the wrist give 0.2-0.5 mrad), not
    # a blocked arm (28-165 mrad measured); equal to settle_tolerance: the timeout always raises
    settle_rest_tolerance: float = 0.001


FINGER_SERVO_KP = 5000.0  # N/m, the position servo of each RG2 finger (model.py)


@dataclass
class GripperConfig:
    max_width: float = 0.110  # m, RG2 stroke 0-110 mm
    min_force: float = 3.0  # N
    max_force: float = 40.0  # N
    default_force: float = 40.0  # N, VPG closes the RG2 at full force
    closing_speed: float = 0.5  # m/s of the jaw gap at the servo's speed limit (sim is faster than
    # the real RG2's ~0.15 m/s; config so a slower, more realistic close can be chosen)
    # m: the servo's commanded half gap never leads the fingers' actual half gap by more than
    # this, so a finger freed by an object slipping out of the squeeze jumps at most this far
    # before it is back on the closing_speed ramp, as on the speed-controlled RG2; it must let
    # the servo reach max_force (servo_lead * FINGER_SERVO_KP >= 1.2 max_force). 0: the
    # commanded gap ramps to closed behind a blocked finger, which then springs the whole way
    # shut at the force limit and flings the slipping object (measured: 39 of 480 off-centre
    # grasps threw an object > 10 cm, 11 with 0.012; docs/experiments/lost_objects.md section 10).
    servo_lead: float = 0.012
    finger_friction: float = 1.0  # sliding friction of the finger pads
    detect_width: float = 0.005  # m: a closed gap above this means an object is between the pads
    settle_timeout: float = 1.0  # s of simulated time allowed for an open/close


@dataclass
class CameraConfig:
    width: int = 640
    height: int = 480
    fy: float = 615.0  # px, D435 colour stream at 640 x 480 (fx = fy: square pixels)
    position: list[float] = field(default_factory=lambda: [-0.55, 0.0, 0.80])  # m in base
    look_at: list[float] = field(default_factory=lambda: [-0.5, 0.0, 0.0])  # m in base
    right: list[float] = field(default_factory=lambda: [0.0, -1.0, 0.0])  # image +u in base, approx
    znear: float = 0.1  # m
    zfar: float = 3.0  # m
    depth_noise_std: float = 0.0  # m, Gaussian noise added to depth (seeded); 0 = exact
    depth_min: float = 0.105  # m, closer returns are reported as 0 (unknown), like the D435's minz
    shadows: bool = False  # 20x slower on a software renderer, no effect on depth
    offscreen_samples: int = 0  # multisampling; 0 keeps a frame well under 40 ms on llvmpipe
    # A pushgrasp-calibrate pose file: when set, the camera reports its pose and depth scale
    # (hal.camera_pose) instead of the true ones, as a calibrated real camera does.
    pose_file: str | None = None


@dataclass
class SceneConfig:
    table_size: list[float] = field(default_factory=lambda: [1.4, 1.2])  # m (x, y), top at z = 0
    table_center: list[float] = field(default_factory=lambda: [-0.45, 0.0])  # m
    drop_margin: float = 0.04  # m, object boxes start inside the workspace shrunk by this
    drop_candidates: int = 8  # seeded x, y tried per object; the lowest start wins
    drop_clearance: float = 0.01  # m between stacked bounding boxes at the drop
    settle_speed: float = 0.001  # m/s: settled when every object is slower than this
    settle_min_time: float = 0.3  # s simulated before settling is tested
    settle_max_time: float = 8.0  # s simulated at most (dense piles can creep for 4-6 s)
    # m: an object counts as out of the workspace once its centre lies this far outside the box
    # (0: as soon as it crosses the edge); 0.01 keeps an object that is still half in the
    # heightmap in play, as VPG, which ends a run from the heightmap, would
    # (docs/experiments/lost_objects.md section 11)
    out_margin: float = 0.0
    lifted_height: float = 0.08  # m above the table: an object this high is "lifted" (removed)
    fault_speed: float = 10.0  # m/s: an object faster than this is an exploding simulation
    max_overlap: float = 0.003  # m: a placed test case overlapping more than this is an error
    fault_penetration: float = 0.02  # m: a contact deeper than this is a fault (transients of
    # a block landing on another at 2 m/s reach ~13 mm for one step)
    table_friction: list[float] = field(default_factory=lambda: [0.5, 0.005, 0.0001])


@dataclass
class SimConfig:
    """Everything ``SimWorld`` needs; hydra group ``robot=sim``."""

    backend: str = "sim"
    # N: a motion run with ``stop_on_contact`` (the primitives' descents) stops where it is as
    # soon as the contact force on the gripper exceeds this, as a guarded move on the real arm
    # does; 0: it presses on to the end and stalls there (up to the joint torque limits). The
    # real arm's key (``hal.real.config.RealConfig.contact_stop_force``): one name for both
    contact_stop_force: float = 0.0
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        validate(self)


def validate(cfg: SimConfig) -> None:
    """Raise ``ValueError`` naming the bad field and the fix."""
    cfg.physics = as_subconfig(PhysicsConfig, cfg.physics)
    cfg.arm = as_subconfig(ArmConfig, cfg.arm)
    cfg.gripper = as_subconfig(GripperConfig, cfg.gripper)
    cfg.camera = as_subconfig(CameraConfig, cfg.camera)
    cfg.scene = as_subconfig(SceneConfig, cfg.scene)
    p, a, g, c, s = cfg.physics, cfg.arm, cfg.gripper, cfg.camera, cfg.scene
    if not 0 < p.timestep <= 0.01:
        raise ValueError(f"robot.physics.timestep must be in (0, 0.01] s, got {p.timestep}")
    if p.integrator not in ("euler", "implicit", "implicitfast"):
        raise ValueError(f"robot.physics.integrator must be euler|implicit|implicitfast "
                         f"(step1/step2 control needs one of these), got {p.integrator!r}")
    if p.cone not in ("pyramidal", "elliptic"):
        raise ValueError(f"robot.physics.cone must be pyramidal|elliptic, got {p.cone!r}")
    if a.controller not in ("computed_torque", "pd_gravcomp"):
        raise ValueError(f"robot.arm.controller must be computed_torque|pd_gravcomp, "
                         f"got {a.controller!r}")
    for name in ("pd_kp", "pd_kd", "armature", "effort_limit", "home_q"):
        if len(getattr(a, name)) != 6:
            raise ValueError(f"robot.arm.{name} needs 6 values (one per joint), "
                             f"got {len(getattr(a, name))}")
    if not a.settle_rest_tolerance >= a.settle_tolerance > 0:
        raise ValueError(f"robot.arm needs settle_rest_tolerance >= settle_tolerance > 0 rad, got "
                         f"{a.settle_rest_tolerance} and {a.settle_tolerance}")
    if a.kp <= 0 or a.kd <= 0:
        raise ValueError(f"robot.arm.kp and kd must be > 0, got kp={a.kp}, kd={a.kd}")
    if not cfg.contact_stop_force >= 0:
        raise ValueError(f"robot.contact_stop_force must be >= 0 N (0: off), got "
                         f"{cfg.contact_stop_force}")
    if not 0 < g.max_width <= 0.2:
        raise ValueError(f"robot.gripper.max_width must be in (0, 0.2] m, got {g.max_width}")
    if not 0 < g.min_force <= g.default_force <= g.max_force:
        raise ValueError("robot.gripper forces must satisfy 0 < min_force <= default_force <= "
                         f"max_force, got {g.min_force}, {g.default_force}, {g.max_force}")
    if g.servo_lead < 0 or 0 < g.servo_lead * FINGER_SERVO_KP < 1.2 * g.max_force:
        raise ValueError(f"robot.gripper.servo_lead must be 0 (off) or at least "
                         f"{1.2 * g.max_force / FINGER_SERVO_KP:.4f} m so the finger servos reach "
                         f"max_force {g.max_force} N, got {g.servo_lead}")
    if c.width <= 0 or c.height <= 0 or c.fy <= 0:
        raise ValueError(f"robot.camera width/height/fy must be > 0, got {c.width}, {c.height}, "
                         f"{c.fy}")
    for name in ("position", "look_at", "right"):
        if len(getattr(c, name)) != 3:
            raise ValueError(f"robot.camera.{name} needs 3 values (x, y, z in metres)")
    if not 0 < c.znear < c.zfar:
        raise ValueError(f"robot.camera needs 0 < znear < zfar, got {c.znear}, {c.zfar}")
    if c.depth_noise_std < 0:
        raise ValueError(f"robot.camera.depth_noise_std must be >= 0 m, got {c.depth_noise_std}")
    if len(s.table_size) != 2 or len(s.table_center) != 2:
        raise ValueError("robot.scene.table_size and table_center need 2 values (x, y)")
    if s.settle_max_time <= 0 or s.settle_speed <= 0:
        raise ValueError("robot.scene.settle_max_time and settle_speed must be > 0")
    if not 0 <= s.out_margin <= 0.05:
        raise ValueError(f"robot.scene.out_margin must be in [0, 0.05] m (how far past the "
                         f"workspace edge an object's centre may lie and stay in play), got "
                         f"{s.out_margin}")
