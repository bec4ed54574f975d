"""The real cell: a UR5 over RTDE + URScript, an OnRobot RG2 and a RealSense D435.

``RealCell(RealConfig(...))`` bundles the devices; ``hal.fake.FakeURController`` is a
loopback UR controller for trying all of it without a robot. ``pyrealsense2`` (the ``real``
extra) is imported only when the camera connects.
"""

from pushgrasp.hal.real.arm import UR5Arm
from pushgrasp.hal.real.camera import RealSenseCamera
from pushgrasp.hal.real.cell import RealCell
from pushgrasp.hal.real.config import RealConfig
from pushgrasp.hal.real.gripper import RG2Gripper

__all__ = ["RealCell", "RealConfig", "RG2Gripper", "RealSenseCamera", "UR5Arm"]
