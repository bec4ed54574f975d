"""Configuration of the motion primitives (``conf/primitives/default.yaml``, key ``primitives``).

The fields mirror ``pushgrasp/conf/primitives/default.yaml`` exactly. Paper values: a 0.10 m push
(section 3.4.3) and a grasp 3 cm below the surface point (section 3.4.4). Where the paper is
silent the values are ours, for smooth (jerk-limited or quintic) motion, and explained beside
each field; the robot time they give a primitive is in docs/PERFORMANCE_NOTES.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class PrimitiveConfig:
    """Geometry, speeds and thresholds of ``control.push`` / ``control.grasp``."""

    # -- tool geometry -------------------------------------------------------------------------
    # tool0 -> TCP (x, y, z in m; rx, ry, rz in rad, extrinsic x-y-z): the TCP is the middle of
    # the RG2 fingertip ends, 0.20 m out of the flange. TCP axes: z = approach direction (out of
    # the flange), x = the jaw's closing axis. Same numbers on the simulated and the real RG2.
    tcp_offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.20, 0.0, 0.0, 0.0])

    # -- heights (m above the table unless said otherwise) ----------------------------------------
    approach_height: float = 0.10  # descents start this far above the target (straight down)
    travel_height: float = 0.15  # the approach point is never lower than this above the table
    lift_height: float = 0.12  # after closing, the fingertips rise this far straight up
    # -- grasp ------------------------------------------------------------------------------------
    # The fingertips go this far below the surface point. The paper says 3 cm; 3.6 cm is the
    # default because at 3 cm the pads pinch a round body of 6-7 cm (the lying bottle) 2 mm
    # above its widest point and it is squeezed out on the way home: measured over 126 isolated
    # grasps of the 17 shapes, 7 dropped at 3 cm, 2 at 3.6 cm (docs/EXPERIMENTS.md). 0.03 is the
    # paper's value.
    grasp_depth: float = 0.036
    # Lowest fingertip height of a grasp. VPG stops its RG2 tip point 2 cm above the table, but
    # that point sits higher up the fingers than the fingertip ends we use as TCP. 2 mm lets the
    # pads pinch flat objects (scissors 7 mm, a fork 6 mm, a wrench 8 mm thick: 24 of 24 isolated
    # grasps held at 2 mm, 3 of 15 at 6 mm) while clearing the table by far more than the sim's
    # ~0.3 mm tracking error; primitives=real raises it to 2 cm for a real cell's calibration.
    grasp_min_height: float = 0.002
    grasp_width: float | None = None  # m the fingers open to before a grasp (None: fully open)
    # "full": open to ``grasp_width`` (the paper: fully) before every grasp. "fit": the workcell
    # opens just wide enough that both pads come down clear of what the heightmap shows above
    # the fingertips, plus ``grasp_clearance`` (perception.grasp_opening; fully open if no
    # opening is clear). Not the paper's: docs/EXPERIMENTS.md section 13.
    grasp_opening: str = "full"
    # "any": the agent's greedy grasp is the best Q (the paper). "clear": the best of the 300
    # highest-Q grasps whose pads can land clear (perception.grasp_opening.clear_opening), the
    # best grasp where none can. "enclosing": ... whose pads land clear and whose centre line
    # comes down on something (perception.grasp_opening.encloses_something). "centred": ...
    # and on something on both sides of the grasp point across the jaw (the object spans the
    # grasp point rather than lying beside it). The labels' argmax takes the same check. Not
    # the paper's: docs/EXPERIMENTS.md sections 13-15.
    grasp_landing: str = "any"
    grasp_clearance: float = 0.01  # m added to each side of a fitted opening while it stays clear
    # With a fitted opening or a landing check: a grasp point that walls surround (the floor of
    # an open cup, the hole of a roll of tape) opens past them, as the paper's fully open jaw
    # does, instead of closing on the floor (perception.grasp_opening.surrounded); the landing
    # check counts such a grasp as enclosing and centred. Not the paper's (which always opens
    # fully): docs/EXPERIMENTS.md section 26.
    grasp_straddle: bool = False
    # With a landing check: skip a grasp whose jaw lies along a wall at most this thick (m):
    # through the grasp point the object runs no wider across the jaw, and farther along it
    # (perception.grasp_opening.along_thin_wall; a cup's rim with the jaw along the rim slips).
    # None: no such check (the paper). docs/EXPERIMENTS.md section 26.
    grasp_wall_thickness: float | None = None
    finger_thickness: float = 0.010  # m, an RG2 pad along the jaw axis (the fitted opening)
    finger_width: float = 0.020  # m, an RG2 pad across the jaw axis
    # m, the RG2's finger bars below its housing: a straddled wall taller than this above the
    # fingertips would meet the housing (grasp_straddle)
    finger_length: float = 0.085
    grasp_force: float = 40.0  # N (RG2 3-40 N; VPG closes at full force)
    # Eq. 42: success if the finger gap after the lift exceeds this (antipodal distance, m).
    grasp_success_width: float = 0.005
    # -- push -------------------------------------------------------------------------------------
    push_length: float = 0.10  # m along theta (section 3.4.3)
    push_min_height: float = 0.010  # fingertips never lower than this above the table in a push
    push_retreat_height: float = 0.10  # the fingers rise this far after the push
    # Jaw orientation during a push, relative to the push direction (rad): 0 = the closed
    # fingers advance along the jaw axis (VPG rotates the gripper with the push direction).
    push_jaw_angle: float = 0.0
    # -- speeds -----------------------------------------------------------------------------------
    joint_velocity: float = math.pi  # rad/s, free-space moves (UR5 limit)
    joint_acceleration: float = 20.0  # rad/s^2 (fast: one grasp ~2 s of robot time)
    joint_jerk: float = 200.0  # rad/s^3
    linear_velocity: float = 1.0  # m/s of the TCP on straight descents and lifts (UR5 max)
    linear_acceleration: float = 10.0  # m/s^2 (peak of the quintic time scaling)
    push_velocity: float = 0.25  # m/s of the TCP along the push (URScript movel default)
    waypoint_spacing: float = 0.005  # m between IK samples of a straight-line motion
    max_joint_step: float = 0.25  # rad: larger jumps between IK samples mean a singularity
    # -- home -------------------------------------------------------------------------------------
    # Where a primitive ends, out of the camera's view (None: stay at the retreat pose); the
    # default is the simulated arm's home (fingertips 0.25 m above x = -0.15, y = -0.11 m).
    home_joints: list[float] | None = field(
        default_factory=lambda: [0.0, -2.379, 1.988, -1.18, -1.571, 1.571])
    return_home: bool = True

    def __post_init__(self) -> None:
        validate(self)


GRASP_LANDINGS = ("any", "clear", "enclosing", "centred")


def grasp_tip_height(cfg: PrimitiveConfig, surface: float) -> float:
    """Fingertips' height above the table at the bottom of a grasp onto a surface point
    ``surface`` m above the table: ``grasp_depth`` below it, never under ``grasp_min_height``
    (section 3.4.4)."""
    return max(float(surface) - cfg.grasp_depth, cfg.grasp_min_height)


def grasp_full_opening(cfg: PrimitiveConfig, max_width: float) -> float:
    """The jaw's opening before a grasp without a fitted width: ``grasp_width`` (None: fully
    open), never wider than the gripper's ``max_width``."""
    return min(cfg.grasp_width if cfg.grasp_width is not None else max_width, max_width)


def validate(cfg: PrimitiveConfig) -> None:
    """Raise ``ValueError`` naming the bad field and what it must be."""
    if len(cfg.tcp_offset) != 6 or not all(math.isfinite(float(v)) for v in cfg.tcp_offset):
        raise ValueError("primitives.tcp_offset needs 6 finite numbers (x y z m, rx ry rz rad), "
                         f"got {cfg.tcp_offset}")
    positive = ("approach_height", "travel_height", "lift_height", "grasp_depth",
                "grasp_force", "push_length", "joint_velocity", "joint_acceleration",
                "joint_jerk", "linear_velocity", "linear_acceleration", "push_velocity",
                "waypoint_spacing", "max_joint_step", "push_retreat_height")
    for name in positive:
        v = getattr(cfg, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"primitives.{name} must be a positive number, got {v!r}")
    for name in ("grasp_min_height", "push_min_height", "grasp_success_width"):
        v = getattr(cfg, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ValueError(f"primitives.{name} must be a number >= 0, got {v!r}")
    if cfg.grasp_width is not None and not 0 < cfg.grasp_width <= 0.2:
        raise ValueError(f"primitives.grasp_width must be in (0, 0.2] m or null, "
                         f"got {cfg.grasp_width}")
    if cfg.grasp_opening not in ("full", "fit"):
        raise ValueError(f"primitives.grasp_opening must be 'full' (open to grasp_width) or "
                         f"'fit' (fitted to the heightmap), got {cfg.grasp_opening!r}")
    if not isinstance(cfg.grasp_straddle, bool):
        raise ValueError(f"primitives.grasp_straddle must be true or false, got "
                         f"{cfg.grasp_straddle!r}")
    if cfg.grasp_wall_thickness is not None and not (
            isinstance(cfg.grasp_wall_thickness, int | float)
            and math.isfinite(cfg.grasp_wall_thickness) and cfg.grasp_wall_thickness > 0):
        raise ValueError(f"primitives.grasp_wall_thickness must be a number > 0 (m) or null, "
                         f"got {cfg.grasp_wall_thickness!r}")
    if cfg.grasp_landing == "any" and (cfg.grasp_wall_thickness is not None or (
            cfg.grasp_straddle and cfg.grasp_opening == "full")):
        raise ValueError("primitives.grasp_wall_thickness and grasp_straddle act through the "
                         "landing check (grasp_straddle also through grasp_opening=fit): with "
                         "grasp_landing=any and a full opening they would change nothing; set "
                         "grasp_landing to clear, enclosing or centred, or leave them off")
    if cfg.grasp_landing not in GRASP_LANDINGS:
        raise ValueError(f"primitives.grasp_landing must be 'any' (the best Q), 'clear' (only "
                         f"grasps whose pads land clear), 'enclosing' (... and centred on "
                         f"something) or 'centred' (... on both sides of the grasp point), got "
                         f"{cfg.grasp_landing!r}")
    for name, low, high in (("grasp_clearance", 0.0, 0.1), ("finger_thickness", 1e-4, 0.1),
                            ("finger_width", 1e-4, 0.1), ("finger_length", 1e-4, 0.3)):
        v = getattr(cfg, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and low <= v <= high):
            raise ValueError(f"primitives.{name} must be a number of metres in [{low}, {high}], "
                             f"got {v!r}")
    if cfg.home_joints is not None and len(cfg.home_joints) != 6:
        raise ValueError(f"primitives.home_joints needs 6 joint angles (rad) or null, "
                         f"got {cfg.home_joints}")
