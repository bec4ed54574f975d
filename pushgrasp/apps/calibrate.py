"""``pushgrasp-calibrate``: camera pose and depth scale from a checkerboard on the gripper.

    pushgrasp-calibrate                 # simulation: writes runs/calibrate/<time>/camera_pose.json
    pushgrasp-calibrate robot=real output=/etc/pushgrasp/camera_pose.json \\
        initial_position=[-0.58,0.0,0.75]
    pushgrasp-calibrate grid.counts=[4,4,3] solver.inlier_threshold=0.003
    pushgrasp-calibrate robot=twin robot.time_scale=4 output=/tmp/twin_pose.json

The arm carries the board (``target.*``; in the simulation it is attached to the RG2 for this run)
to every point of ``grid`` with the board's face turned towards ``initial_position`` (a rough
guess of the camera position; by default the camera's configured pose), measures it, and solves
the camera pose as ``perception.calibration`` explains. It prints one residual per pose and writes
``output`` (JSON: ``T_base_cam`` 4x4 and ``depth_scale``; by default ``camera_pose.json`` in the
run's output directory, never the current directory) atomically: an existing file is replaced only
by a complete new solution. It prints the file's path; a camera config reads it through
``robot.camera.pose_file=<path>``.
Where the cell knows its camera's true pose (the simulation; the twin, whose calibration cell is
``hal.twin.calibration.TwinCalibrationCell``: the board moved by the arm, the frames read through
the RealSense SDK), the app also prints the solution's error against it (mm, degrees) and stores
it in the pose file as ``error_vs_true_pose``.
Poses where the board is not seen are skipped with a warning; with fewer than
``solver.min_poses`` usable poses the app stops with an error and writes nothing.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

from pushgrasp.apps.cli import UserError, hydra_app
from pushgrasp.apps.config import backend_of, register, typed
from pushgrasp.hal.real import RealCell
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.perception.calibration import (
    CalibrationError,
    CalibrationRun,
    calibrate,
    load_camera_pose,
    pose_error,
    target_transform,
    write_camera_pose,
)
from pushgrasp.perception.config import CalibrationConfig

__all__ = ["CalibrateAppConfig", "calibrate_config", "build_calibration_world", "run_calibration",
           "true_camera_pose", "main"]

POSE_FILE = "camera_pose.json"


@dataclass
class CalibrateAppConfig(CalibrationConfig):
    """``pushgrasp-calibrate`` (``conf/calibrate.yaml``)."""

    robot: Any = MISSING  # SimConfig | RealConfig, by the schema/robot interpolation
    output: str | None = None  # the pose file; null: camera_pose.json in the output directory
    initial_position: list[float] | None = None  # m, camera guess; null: the camera's pose
    seed: int = 0
    verbose: bool = False  # a user's mistake shows its traceback too


class RealCalibrationCell(RealCell):
    """The real cell whose camera measures in its own frame: an old pose file is never
    applied; its pose, where one exists, only aims the board (``camera_pose_known``)
    when ``initial_position`` is not given."""

    def __init__(self, robot: RealConfig) -> None:
        super().__init__(robot)
        try:
            previous, _ = load_camera_pose(robot.camera.pose_file)
        except (FileNotFoundError, ValueError):
            previous = None
        self.camera = RealSenseCamera(robot.camera, T_base_cam=np.eye(4) if previous is None
                                      else previous)
        self.camera_pose_known = previous is not None


def _register() -> None:
    register()
    ConfigStore.instance().store(name="calibrate_schema", node=CalibrateAppConfig)


_register()


def calibrate_config(cfg: DictConfig) -> CalibrateAppConfig:
    """The composed ``pushgrasp-calibrate`` config, typed once at the app's entry
    (``config.typed``: each section validated)."""
    return typed(cfg, CalibrateAppConfig)


def calibration_config(cfg: CalibrateAppConfig) -> CalibrationConfig:
    """The calibration sections of the app config."""
    return CalibrationConfig(target=cfg.target, grid=cfg.grid, measure=cfg.measure,
                             solver=cfg.solver, motion=cfg.motion)


def build_calibration_world(cfg: CalibrateAppConfig, calib: CalibrationConfig | None = None):
    """The robot of ``cfg.robot``; in the simulation and on the twin with the board mounted on
    the gripper of the MuJoCo cell (on the twin the board is moved over URScript and seen
    through the RealSense SDK: ``hal.twin.calibration``)."""
    calib = calib or calibration_config(cfg)
    robot = cfg.robot
    backend = backend_of(robot)
    if backend in ("sim", "twin"):
        from pushgrasp.hal.sim.calibration_target import BoardGeometry, checkerboard_hook

        t = calib.target
        hook = checkerboard_hook(BoardGeometry(
            inner_corners=(int(t.inner_corners[0]), int(t.inner_corners[1])),
            square_size=float(t.square_size), margin=float(t.margin),
            thickness=float(t.thickness), T_parent_target=target_transform(t).tolist(),
        ))
        if backend == "twin":
            from pushgrasp.hal.twin.calibration import twin_calibration_cell

            try:
                return twin_calibration_cell(robot, seed=int(cfg.seed), spec_hook=hook)
            except OSError as exc:  # a port in use
                raise ValueError(f"robot=twin: {exc.strerror or exc} (robot.rtde_port, "
                                 "robot.script_port, robot.dashboard_port; 0: OS-chosen)"
                                 ) from None
        from pushgrasp.hal.sim.world import SimWorld

        return SimWorld(robot, seed=int(cfg.seed), spec_hook=hook)
    if not isinstance(robot, RealConfig):
        raise ValueError(f"robot={backend}: no calibration cell is built for this backend")
    return RealCalibrationCell(robot)


def _warn(msg: str) -> None:
    print(f"[calibrate] warning: {msg}", file=sys.stderr)


def run_calibration(cfg: CalibrateAppConfig, world: Any | None = None, camera: Any | None = None,
                    log=print) -> tuple[CalibrationRun, str]:
    """Collect, solve, report and write; returns the run and the pose file's path.

    ``world``/``camera`` may be given (tests wrap the camera); by default they are built from
    ``cfg``."""
    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.control.motion import move_joints

    calib = calibration_config(cfg)
    cell = world if world is not None else build_calibration_world(cfg, calib)
    arm, cam = cell.arm, camera if camera is not None else cell.camera
    motion = PrimitiveConfig(joint_velocity=calib.motion.max_velocity,
                             joint_acceleration=calib.motion.max_acceleration,
                             joint_jerk=calib.motion.max_jerk)
    with arm, cam:
        if cfg.initial_position is not None:
            guess = np.asarray(list(cfg.initial_position), dtype=float)
            if guess.shape != (3,):
                raise ValueError(f"initial_position needs 3 values (x, y, z in m), got "
                                 f"{list(cfg.initial_position)}")
        elif getattr(cell, "camera_pose_known", True):
            guess = np.asarray(cam.pose, dtype=float)[:3, 3]
        else:
            raise ValueError("no camera pose to aim the board at (no earlier pose file): give "
                             "initial_position=[x,y,z], a rough camera position in metres")
        log(f"[calibrate] {int(np.prod(calib.grid.counts))} grid poses, board facing "
            f"{np.round(guess, 3).tolist()}")
        run = calibrate(arm, cam, lambda q: move_joints(arm, q, motion), calib, guess,
                        warn=_warn)
        if motion.home_joints is not None:
            move_joints(arm, np.asarray(motion.home_joints), motion)
    log("[calibrate] residuals |p_base - T_base_cam(s p_cam)|:")
    log(run.report())
    extra = {"robot": backend_of(cfg.robot), "n_planned": len(run.correspondences),
             "n_skipped": sum(1 for c in run.correspondences if c.skipped)}
    truth = true_camera_pose(cell)
    if truth is not None:
        dist, angle = pose_error(run.result.T_base_cam, truth)
        extra["error_vs_true_pose"] = {"translation_m": dist, "rotation_deg": angle}
        log(f"[calibrate] error against the true camera pose: {dist * 1e3:.2f} mm, "
            f"{angle:.3f} deg")
    path = write_camera_pose(output_path(cfg), run.result, intrinsics=cam.intrinsics,
                             extra=extra)
    with np.printoptions(precision=5, suppress=True):
        log(f"[calibrate] T_base_cam =\n{run.result.T_base_cam}\n[calibrate] depth_scale = "
            f"{run.result.depth_scale:.5f}\n[calibrate] wrote {os.path.abspath(path)} (use it with "
            f"{pose_file_key(cfg)}={os.path.abspath(path)})")
    return run, path


def pose_file_key(cfg: CalibrateAppConfig) -> str:
    """The override that points a later run's camera at the pose file."""
    return ("robot.real.camera.pose_file" if backend_of(cfg.robot) == "twin"
            else "robot.camera.pose_file")


def true_camera_pose(world: Any) -> np.ndarray | None:
    """The camera's true ``T_base_cam`` where the cell knows it (the simulation, the twin:
    ``world.true_camera_pose`` or ``world.camera.true_pose``); None on a real cell."""
    truth = getattr(world, "true_camera_pose", None)
    if truth is None:
        truth = getattr(getattr(world, "camera", None), "true_pose", None)
    return None if truth is None else np.asarray(truth, dtype=float)


def output_path(cfg: CalibrateAppConfig) -> str:
    """``output``, or ``camera_pose.json`` in Hydra's output directory of this run."""
    if cfg.output:
        return str(cfg.output)
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    # composed configs (tests, other apps' compose) leave HydraConfig set but without a run
    hydra_cfg: Any = HydraConfig.get() if HydraConfig.initialized() else None  # a DictConfig
    out = (OmegaConf.select(hydra_cfg, "runtime.output_dir", default=None,
                            throw_on_missing=False) if hydra_cfg is not None else None)
    if not out:
        raise ValueError("output is not set and there is no Hydra output directory: give "
                         "output=<path of the pose file>")
    return os.path.join(str(out), POSE_FILE)


@hydra_app("pushgrasp-calibrate", "calibrate")
def main(composed: DictConfig) -> None:
    world = None
    try:
        cfg = calibrate_config(composed)
        world = build_calibration_world(cfg)
        run_calibration(cfg, world=world)
    except (CalibrationError, ValueError) as exc:
        raise UserError(f"calibration failed, nothing written: {exc}") from exc
    finally:
        close = getattr(world, "close", None)  # the twin's controller
        if callable(close):
            close()


if __name__ == "__main__":
    main()
