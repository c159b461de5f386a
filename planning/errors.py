"""The planning layer's errors: one root, typed subclasses that name the bad input and what is valid."""

from __future__ import annotations

from collections.abc import Iterable


class PlanningError(Exception):
    """Root of every error raised by :mod:`planning`."""


class PlanningInputError(PlanningError, ValueError):
    """A configuration, world, problem file or argument that planning cannot use."""


class UnknownPlannerError(PlanningInputError, KeyError):
    """An OMPL planner name that the installed bindings do not provide."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name = name
        self.known = sorted(known)
        super().__init__(f"unknown OMPL planner {name!r}; valid planners: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class UnknownTargetError(PlanningInputError, KeyError):
    """A target id or template name that the world does not hold."""

    def __init__(self, target: str, known: Iterable[str]):
        self.target = target
        self.known = sorted(known)
        super().__init__(f"no graspable target {target!r} in the world; targets: {', '.join(self.known)}")

    def __str__(self) -> str:
        return self.args[0]


class InCollisionError(PlanningError):
    """A configuration that must be collision-free is not; ``pairs`` names what touches."""

    what = "configuration"

    def __init__(self, q, pairs: Iterable[tuple[str, str]] = ()):
        self.q = tuple(float(v) for v in q)
        self.pairs = tuple(pairs)
        touching = ", ".join(f"{a}-{b}" for a, b in self.pairs[:5]) or "joint limits"
        super().__init__(f"{self.what} {list(round(v, 4) for v in self.q)} is in collision: {touching}")


class StartInCollision(InCollisionError):
    """The start configuration is in collision or outside the joint limits."""

    what = "start configuration"


class GoalInCollision(InCollisionError):
    """A goal configuration is in collision or outside the joint limits."""

    what = "goal configuration"


class PlanningTimeout(PlanningError):
    """The planner found no path within its time budget."""

    def __init__(self, planner: str, timeout_s: float):
        self.planner = planner
        self.timeout_s = timeout_s
        super().__init__(f"{planner} found no collision-free path within {timeout_s:.3g} s")


class NoReachableGrasp(PlanningError):
    """No grasp candidate of the target has a collision-free IK solution for its pre-grasp and grasp."""


class GraspDoesNotFit(NoReachableGrasp):
    """No cylinder of the target is thin enough for the open gripper to straddle (denser sampling
    cannot help)."""


class CartesianPathError(PlanningError):
    """A straight tcp line (approach or retreat) could not be followed by IK without collision."""


class TrajectoryCheckError(PlanningError):
    """The dense re-check of a trajectory found a colliding or out-of-limits state."""

    def __init__(self, t_s: float, q, pairs: Iterable[tuple[str, str]] = ()):
        self.t_s = float(t_s)
        self.q = tuple(float(v) for v in q)
        self.pairs = tuple(pairs)
        touching = ", ".join(f"{a}-{b}" for a, b in self.pairs[:5]) or "joint limits"
        super().__init__(f"trajectory invalid at t = {self.t_s:.3f} s: {touching}")


class TimeParameterizationError(PlanningError):
    """TOPP-RA could not time the path within the velocity and acceleration limits."""
