"""Robot models (URDF -> Pinocchio), kinematics, mounts and arm drivers."""

from robot.arm import Arm
from robot.corrected_arm import OffsetCorrectedArm, limits_within_offsets
from robot.dynamixel import DynamixelArm, DynamixelConfig
from robot.dynamixel_emulator import EmulatedBus
from robot.errors import (
    ConfigurationError,
    DriverError,
    FrameNotFoundError,
    RobotDescriptionError,
    RobotError,
    TrajectoryError,
    UnknownRobotError,
)
from robot.loader import load_robot, robot_names
from robot.model import IKResult, RobotModel
from robot.mount import Mount, planar_pose
from robot.sim_arm import SimulatedArm
from robot.trajectory import JointTrajectory

__all__ = [
    "Arm",
    "ConfigurationError",
    "DriverError",
    "DynamixelArm",
    "DynamixelConfig",
    "EmulatedBus",
    "FrameNotFoundError",
    "IKResult",
    "JointTrajectory",
    "Mount",
    "OffsetCorrectedArm",
    "RobotDescriptionError",
    "RobotError",
    "RobotModel",
    "SimulatedArm",
    "TrajectoryError",
    "UnknownRobotError",
    "limits_within_offsets",
    "load_robot",
    "planar_pose",
    "robot_names",
]
