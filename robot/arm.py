"""The arm-driver protocol: what the loop, the planner and the tools need from any arm."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from robot.trajectory import JointTrajectory


@runtime_checkable
class Arm(Protocol):
    """A position-controlled arm with a parallel gripper.

    Joint positions are radians in the model's joint order; gripper width is the
    opening between the fingers in metres.
    """

    joint_names: tuple[str, ...]

    def read_q(self) -> np.ndarray:
        """Measured joint positions (n,) in radians."""
        ...

    def move_to(self, q: np.ndarray, speed_scale: float = 0.5) -> None:
        """Go to ``q`` at ``speed_scale`` times the velocity limits; block until there."""
        ...

    def execute(self, trajectory: JointTrajectory) -> None:
        """Follow a timed joint trajectory; block until its end."""
        ...

    def gripper_open(self) -> None: ...

    def gripper_close(self) -> None: ...

    def gripper_width(self) -> float:
        """Measured opening between the fingers, metres."""
        ...

    def close(self) -> None:
        """Stop and release the hardware (torque off where that is safe)."""
        ...
