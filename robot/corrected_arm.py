"""An arm seen through a calibrated zero-offset table: the model's joint angles in, the model's out.

A calibration (``estimation.calibrate_hand_eye`` with joint offsets) estimates how far each
encoder reads from the joint's true angle. Wrapping the driver once makes every layer above
(IK, planning, forward kinematics of the readings) work in true joint angles without knowing
about the offsets: readings are corrected on the way up, commands on the way down.
"""

from __future__ import annotations

import numpy as np

from robot.arm import Arm
from robot.errors import ConfigurationError
from robot.model import RobotModel
from robot.trajectory import JointTrajectory


def limits_within_offsets(robot: RobotModel, joint_offset_rad: np.ndarray) -> RobotModel:
    """``robot`` with its joint limits narrowed so that true angle and encoder command both stay inside.

    A driver checks what it is commanded (encoder angles) against the limits, the joints' true
    angles must respect them too: planning on this model keeps an :class:`OffsetCorrectedArm`'s
    commands valid at the limits.
    """
    d = robot.check_q(joint_offset_rad, "joint_offset_rad")
    lower, upper = robot.lower + np.maximum(-d, 0), robot.upper - np.maximum(d, 0)
    return robot.with_limits(lower, upper)


class OffsetCorrectedArm:
    """An :class:`robot.arm.Arm` whose joint angles are the wrapped arm's minus ``joint_offset_rad``.

    Args:
        arm: the driver (real or simulated); its commands and readings are encoder angles.
        joint_offset_rad: (n,) encoder reading minus true angle per joint, as calibrated.

    Raises:
        ConfigurationError: the offsets are not n finite numbers for the arm's n joints.
    """

    def __init__(self, arm: Arm, joint_offset_rad: np.ndarray):
        offset = np.asarray(joint_offset_rad, dtype=np.float64)
        n = len(arm.joint_names)
        if offset.shape != (n,) or not np.all(np.isfinite(offset)):
            raise ConfigurationError(
                f"joint_offset_rad must hold {n} finite values (one per joint of {arm.joint_names}), "
                f"got shape {offset.shape}"
            )
        self.arm = arm
        self.joint_names = arm.joint_names
        self.joint_offset_rad = offset

    def read_q(self) -> np.ndarray:
        return self.arm.read_q() - self.joint_offset_rad

    def move_to(self, q: np.ndarray, speed_scale: float = 0.5) -> None:
        self.arm.move_to(np.asarray(q, dtype=np.float64) + self.joint_offset_rad, speed_scale)

    def execute(self, trajectory: JointTrajectory) -> None:
        self.arm.execute(JointTrajectory(trajectory.t_s, trajectory.q + self.joint_offset_rad))

    def gripper_open(self) -> None:
        self.arm.gripper_open()

    def gripper_close(self) -> None:
        self.arm.gripper_close()

    def gripper_width(self) -> float:
        return self.arm.gripper_width()

    def close(self) -> None:
        self.arm.close()
