"""Motion and the push / grasp primitives (paper sections 3.4.3-3.4.4), over ``hal`` devices only:
Cartesian targets -> IK -> joint trajectories -> ``Arm.execute``."""

from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.control.motion import move_joints, move_linear, move_to_pose
from pushgrasp.control.primitives import PushResult, grasp, push

__all__ = ["PrimitiveConfig", "PushResult", "grasp", "push", "move_joints", "move_linear",
           "move_to_pose"]
