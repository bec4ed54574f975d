"""The MuJoCo model of the cell, built at run time with ``mujoco.MjSpec``: UR5 + RG2 + D435 + table.

Its names (bodies, joints, actuators, camera, collision bits), ``build_spec`` and the
``SimulationFault`` its physics raises; ``physics.SimPhysics`` compiles and steps it.

Frames: the MuJoCo world frame *is* the UR controller's ``base`` frame (URDF ``base``), so every
pose the simulator reports is already in the robot frame. The URDF's ``base_link`` is therefore
placed turned by pi about z (``base`` = ``base_link`` turned by -pi). The table top is the plane
z = 0 and the workspace is ``pushgrasp.workspace.Workspace()`` (VPG's box in front of the robot
along -x).

Choices where the paper and VPG leave the cell open:

* UR5: example-robot-data's ``ur5_robot.urdf`` with its STL collision meshes (MuJoCo uses their
  convex hulls), visuals dropped (MuJoCo cannot read .dae), ``fusestatic`` off so ``tool0``
  survives. Joint armature (reflected rotor inertia) is added; arm links collide with the table
  and objects, not with each other (a UR5 has no self-collision detection either).
* RG2: a parallel jaw on two prismatic fingers (the real RG2 moves its pads on an arc and its
  firmware compensates the depth; here the pads stay at a fixed depth, which is what the
  compensated RG2 looks like to the user). Housing 80 x 45 x 100 mm, finger bars 10 mm thick,
  20 mm wide, 85 mm long; stroke 0-110 mm; fingertip ends ``FINGERTIP_OFFSET`` = 0.20 m from the
  flange along tool0 z; the jaw closes along tool0 **x** (``JAW_AXIS_TOOL0``). Each finger is a
  position servo whose force is limited to the commanded grip force (3-40 N); the commanded gap is
  ramped at ``closing_speed`` so a close is speed- then force-controlled, like the RG2.
* D435: a fixed pinhole camera (fx = fy = 615 px, principal point at the image centre, 640 x 480)
  looking at the workspace from 0.8 m, tilted by 4 degrees; colour and planar depth come from
  MuJoCo's offscreen renderer.
* Collision groups: table, objects and robot are separate bits; the robot never collides with
  itself, everything else collides (see ``COLLIDE_*``).
* Table: a plane (contacts with a plane cost a fraction of box-box contacts), drawn as a
  1.4 x 1.2 m rectangle; for contacts it has no edge, so a pushed-out object stays on the table
  outside the workspace, where ``scene.objects_out()`` reports it.
* Physics ("fast but honest"): 2 ms steps, ``implicitfast``, pyramidal friction cones with
  ``impratio`` 10 (at 1 the blocks slid and crept at mm/s; elliptic cones made piles jitter),
  solver tolerance 1e-6, and MuJoCo's island sleeping: an island at rest costs nothing until
  something touches it, as with the Bullet deactivation VPG's V-REP scenes used (real-time
  factors: docs/PERFORMANCE_NOTES.md, "Physics").
* Arm control: see ``devices`` (computed torque, chosen by measured tracking error).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from functools import lru_cache

import mujoco
import numpy as np

from pushgrasp.hal.interfaces import HardwareError
from pushgrasp.hal.sim.config import FINGER_SERVO_KP, SimConfig
from pushgrasp.kinematics.dynamics import ur5_urdf_path
from pushgrasp.workspace import Workspace

# Public names (other modules attach things to these bodies, e.g. a calibration target).
TOOL0_BODY = "tool0"
BASE_BODY = "base"
GRIPPER_BODY = "rg2"
FINGER_BODIES = ("rg2_finger_left", "rg2_finger_right")
FINGER_JOINTS = ("rg2_finger_left_joint", "rg2_finger_right_joint")
FINGER_ACTUATORS = ("rg2_finger_left_servo", "rg2_finger_right_servo")
CAMERA_NAME = "d435"
TABLE_GEOM = "table"
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARM_ACTUATORS = tuple(f"{j}_motor" for j in ARM_JOINTS)
OBJECT_BODY_PREFIX = "object_"

# RG2 geometry in the tool0 frame (z out of the flange, jaw along x).
JAW_AXIS_TOOL0 = (1.0, 0.0, 0.0)
FINGERTIP_OFFSET = 0.200  # m, flange -> end of the finger pads along tool0 z
FINGER_THICKNESS = 0.010  # m along the jaw axis
FINGER_WIDTH = 0.020  # m across the jaw (tool0 y)
FINGER_LENGTH = 0.085  # m along tool0 z
HOUSING_HALF = (0.040, 0.0225, 0.050)  # m, half sizes of the RG2 body
COUPLING_LENGTH = 0.015  # m, flange adapter
FINGER_MASS = 0.08  # kg each
GRIPPER_MASS = 0.62  # kg housing (RG2 total 0.78 kg)

# Collision bits: a pair collides if (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
COLLIDE_TABLE = 1
COLLIDE_OBJECT = 2
COLLIDE_ROBOT = 4
TABLE_AFFINITY = COLLIDE_OBJECT | COLLIDE_ROBOT
OBJECT_AFFINITY = COLLIDE_TABLE | COLLIDE_OBJECT | COLLIDE_ROBOT
ROBOT_AFFINITY = COLLIDE_TABLE | COLLIDE_OBJECT

SpecHook = Callable[[mujoco.MjSpec], None]


class SimulationFault(HardwareError):
    """The physics diverged (NaN state, exploding velocity); ``world.scene.recover()`` fixes it."""


# --------------------------------------------------------------------------------------------
# The UR5 from example-robot-data
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _ur5_urdf() -> tuple[str, dict[str, bytes]]:
    """The UR5 URDF rewritten for MuJoCo, and its collision meshes as an assets dict."""
    urdf = ur5_urdf_path()  # the same file the Pinocchio dynamics model is built from
    root = str(urdf.parents[1])
    with open(urdf) as f:
        text = f.read()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(r"<gazebo.*?</gazebo>", "", text, flags=re.S)
    text = re.sub(r"<transmission.*?</transmission>", "", text, flags=re.S)
    text = text.replace("package://example-robot-data/robots/ur_description/meshes/ur5/collision/",
                        "")
    text = re.sub(r"<robot ([^>]*)>", r'<robot \1><mujoco><compiler fusestatic="false" '
                  r'strippath="true" discardvisual="false"/></mujoco>', text, count=1)
    mesh_dir = os.path.join(root, "meshes", "ur5", "collision")
    assets = {}
    for name in sorted(os.listdir(mesh_dir)):
        with open(os.path.join(mesh_dir, name), "rb") as f:
            assets[name] = f.read()
    return text, assets


def _ur5_spec(cfg: SimConfig) -> mujoco.MjSpec:
    """A spec holding the UR5 alone, ``base`` at the world origin; the cell is built on it."""
    text, assets = _ur5_urdf()
    robot = mujoco.MjSpec.from_string(text, assets=assets)
    # base_link turned by pi about z, so that URDF `base` coincides with the world frame;
    # quaternions chosen so that the product is exactly the identity
    robot.body("base_link").quat = [0.0, 0.0, 0.0, 1.0]
    robot.body(BASE_BODY).quat = [0.0, 0.0, 0.0, -1.0]
    # the URDF's ee_link carries a 1 cm collision cube at the flange; the gripper replaces it
    for geom in list(robot.body("ee_link").geoms):
        robot.delete(geom)
    for body in robot.bodies:
        for geom in body.geoms:
            geom.contype = COLLIDE_ROBOT
            geom.conaffinity = ROBOT_AFFINITY
            geom.condim = 3
            geom.rgba = [0.75, 0.77, 0.80, 1.0]
    for i, name in enumerate(ARM_JOINTS):
        joint = robot.joint(name)
        joint.armature = float(cfg.arm.armature[i])
        joint.damping = np.array([cfg.arm.damping, 0.0, 0.0]) if np.ndim(joint.damping) else \
            cfg.arm.damping
    for i, name in enumerate(ARM_JOINTS):
        act = robot.add_actuator()
        act.name = ARM_ACTUATORS[i]
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        limit = float(cfg.arm.effort_limit[i])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-limit, limit]
    return robot


def _add_rg2(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    tool0 = spec.body(TOOL0_BODY)
    grip = tool0.add_body()
    grip.name = GRIPPER_BODY
    hx, hy, hz = HOUSING_HALF
    housing_bottom = COUPLING_LENGTH + 2 * hz
    coupling = grip.add_geom()
    coupling.name = "rg2_coupling"
    coupling.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    coupling.size = [0.0375, COUPLING_LENGTH / 2, 0.0]
    coupling.pos = [0.0, 0.0, COUPLING_LENGTH / 2]
    housing = grip.add_geom()
    housing.name = "rg2_housing"
    housing.type = mujoco.mjtGeom.mjGEOM_BOX
    housing.size = [hx, hy, hz]
    housing.pos = [0.0, 0.0, COUPLING_LENGTH + hz]
    for geom in (coupling, housing):
        geom.contype = COLLIDE_ROBOT
        geom.conaffinity = ROBOT_AFFINITY
        geom.rgba = [0.85, 0.85, 0.85, 1.0]
        geom.mass = GRIPPER_MASS / 2
    half_range = cfg.gripper.max_width / 2
    finger_z = housing_bottom + (FINGERTIP_OFFSET - housing_bottom) / 2
    finger_half_len = (FINGERTIP_OFFSET - housing_bottom) / 2
    for side, (body_name, joint_name, act_name) in enumerate(
        zip(FINGER_BODIES, FINGER_JOINTS, FINGER_ACTUATORS, strict=True)
    ):
        sign = -1.0 if side == 0 else 1.0  # left finger on -x, right on +x
        finger = grip.add_body()
        finger.name = body_name
        # inner face of the pad at x = sign * q (q = half gap)
        finger.pos = [sign * FINGER_THICKNESS / 2, 0.0, finger_z]
        joint = finger.add_joint()
        joint.name = joint_name
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE
        joint.axis = [sign, 0.0, 0.0]
        joint.range = [0.0, half_range]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.armature = 0.05
        joint.solref_limit = [0.004, 1.0]  # stiff end stop: 40 N push it < 1 mm past closed
        pad = finger.add_geom()
        pad.name = f"{body_name}_pad"
        pad.type = mujoco.mjtGeom.mjGEOM_BOX
        pad.size = [FINGER_THICKNESS / 2, FINGER_WIDTH / 2, finger_half_len]
        pad.mass = FINGER_MASS
        pad.friction = [cfg.gripper.finger_friction, 0.005, 0.0001]
        pad.contype = COLLIDE_ROBOT
        pad.conaffinity = ROBOT_AFFINITY
        pad.condim = 4  # torsional friction so a pinched block does not spin about the jaw axis
        pad.rgba = [0.2, 0.2, 0.22, 1.0]
        act = spec.add_actuator()
        act.name = act_name
        act.target = joint_name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=FINGER_SERVO_KP, kv=60.0)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-0.02, half_range]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-cfg.gripper.default_force, cfg.gripper.default_force]
    # TCP site: the middle of the fingertip ends
    tcp = grip.add_site()
    tcp.name = "rg2_tcp"
    tcp.pos = [0.0, 0.0, FINGERTIP_OFFSET]
    tcp.size = [0.003, 0.003, 0.003]
    tcp.group = 4


def camera_axes(cfg: SimConfig) -> np.ndarray:
    """Rotation (3x3, columns = x, y, z) of the OpenCV camera frame in base from the config."""
    c = cfg.camera
    pos = np.asarray(c.position, dtype=float)
    z = np.asarray(c.look_at, dtype=float) - pos
    if np.linalg.norm(z) < 1e-6:
        raise ValueError("robot.camera.look_at must differ from robot.camera.position")
    z /= np.linalg.norm(z)
    x = np.asarray(c.right, dtype=float)
    x = x - z * (x @ z)
    if np.linalg.norm(x) < 1e-6:
        raise ValueError("robot.camera.right must not be parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _add_camera(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    c = cfg.camera
    R_cv = camera_axes(cfg)
    R_mj = R_cv @ np.diag([1.0, -1.0, -1.0])  # MuJoCo camera: x right, y up, looks along -z
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_mj.flatten())
    cam = spec.worldbody.add_camera()
    cam.name = CAMERA_NAME
    cam.pos = list(map(float, c.position))
    cam.quat = quat
    cam.fovy = float(np.degrees(2 * np.arctan(c.height / 2 / c.fy)))
    spec.visual.global_.offwidth = max(int(c.width), 640)
    spec.visual.global_.offheight = max(int(c.height), 480)


def _add_table_and_lights(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    s = cfg.scene
    # The table top is a plane (collisions with a plane are far cheaper than with a box); it is
    # drawn as a finite rectangle of table_size but, for contacts, extends without edge, so an
    # object pushed out of the workspace stays on the table outside it (and is counted "out").
    table = spec.worldbody.add_geom()
    table.name = TABLE_GEOM
    table.type = mujoco.mjtGeom.mjGEOM_PLANE
    table.size = [s.table_size[0] / 2, s.table_size[1] / 2, 0.05]
    table.pos = [s.table_center[0], s.table_center[1], 0.0]
    table.rgba = [0.45, 0.45, 0.47, 1.0]
    table.friction = list(map(float, s.table_friction))
    table.contype = COLLIDE_TABLE
    table.conaffinity = TABLE_AFFINITY
    light = spec.worldbody.add_light()
    light.name = "key"
    light.pos = [-0.5, 0.3, 1.5]
    light.dir = [0.0, -0.2, -1.0]
    light.castshadow = bool(cfg.camera.shadows)
    light.diffuse = [0.7, 0.7, 0.7]
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.quality.offsamples = int(cfg.camera.offscreen_samples)
    spec.visual.quality.shadowsize = 2048 if cfg.camera.shadows else 0
    # near/far clip as fractions of the model extent: fix the extent so they are in metres
    spec.stat.extent = 1.0
    spec.visual.map.znear = float(cfg.camera.znear)
    spec.visual.map.zfar = float(cfg.camera.zfar)


def _set_options(spec: mujoco.MjSpec, cfg: SimConfig) -> None:
    p = cfg.physics
    spec.option.timestep = float(p.timestep)
    spec.option.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[p.integrator]
    spec.option.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
                        "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[p.cone]
    spec.option.iterations = int(p.solver_iterations)
    spec.option.ls_iterations = int(p.ls_iterations)
    spec.option.noslip_iterations = int(p.noslip_iterations)
    spec.option.impratio = float(p.impratio)
    spec.option.tolerance = float(p.tolerance)
    if p.sleep:
        # islands of bodies at rest (below sleep_tolerance) are skipped until touched
        spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        spec.option.sleep_tolerance = float(p.sleep_tolerance)
    spec.compiler.autolimits = True


def build_spec(cfg: SimConfig, spec_hook: SpecHook | None = None) -> mujoco.MjSpec:
    """The cell without objects: options, table, lights, UR5, RG2 and camera.

    ``spec_hook(spec)`` runs last, before anything is compiled (e.g. to attach a checkerboard to
    ``GRIPPER_BODY``)."""
    spec = _ur5_spec(cfg)
    spec.modelname = "pushgrasp_cell"
    _set_options(spec, cfg)
    _add_table_and_lights(spec, cfg)
    _add_rg2(spec, cfg)
    _add_camera(spec, cfg)
    if spec_hook is not None:
        spec_hook(spec)
    return spec


def default_workspace() -> Workspace:
    return Workspace()
