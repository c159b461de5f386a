"""The robot layer's errors: one root, typed subclasses that carry the bad value and the valid ones."""

from __future__ import annotations

from collections.abc import Iterable


class RobotError(Exception):
    """Root of every error raised by :mod:`robot`."""


class UnknownRobotError(RobotError, KeyError):
    """A robot name that neither the project nor example-robot-data knows."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name = name
        self.known = sorted(known)
        super().__init__(f"unknown robot {name!r}; known robots: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class FrameNotFoundError(RobotError, KeyError):
    """A frame name that the model does not have."""

    def __init__(self, frame: str, known: Iterable[str]):
        self.frame = frame
        self.known = sorted(known)
        super().__init__(f"no frame {frame!r} in the model; frames: {', '.join(self.known)}")

    def __str__(self) -> str:
        return self.args[0]


class RobotDescriptionError(RobotError):
    """A robot description (URDF and its meshes) that cannot be built into a model."""


class ConfigurationError(RobotError, ValueError):
    """A joint configuration of the wrong shape, not finite, or outside the joint limits."""


class TrajectoryError(RobotError, ValueError):
    """A joint trajectory that is malformed or breaks the arm's limits."""


class DriverError(RobotError):
    """An arm driver could not talk to, or command, its hardware."""
