"""The estimation layer's errors: one root, typed subclasses that name the bad input and what is valid."""

from __future__ import annotations


class EstimationError(Exception):
    """Root of every error raised by :mod:`estimation`."""


class InputError(EstimationError, ValueError):
    """An array, pose or covariance of the wrong shape, not finite, or otherwise unusable."""


class NotEnoughViewsError(EstimationError, ValueError):
    """Fewer views (or usable observations) than the problem needs."""

    def __init__(self, what: str, got: int, need: int):
        self.what = what
        self.got = got
        self.need = need
        super().__init__(f"{what}: got {got} usable views, need at least {need}")


class NotObservableError(EstimationError):
    """The data cannot determine an unknown (for example the hand-eye from rotations about one axis).

    Carries the marginal standard deviations that showed it, so a caller can report them.
    """

    def __init__(self, message: str, std: tuple[float, ...] = ()):
        self.std = std
        super().__init__(message)


class RegistrationError(EstimationError):
    """Two scans could not be registered (too little overlap, too few points, no convergence)."""


class SolverError(EstimationError):
    """The factor graph could not be solved (indeterminate system, no convergence)."""


class DataFormatError(EstimationError, ValueError):
    """A hand-eye data set (poses, corners, streams) that does not follow its format."""
