"""A captured depth frame and the protocol every depth camera (simulated, recorded, real) follows."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from perception.camera import Intrinsics
from perception.errors import DepthImageError


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image.

    Attributes:
        depth: ``(H, W)`` float32 metres along the optical axis, 0 = no return (read-only).
        intrinsics: the camera's intrinsics.
        time_s: capture time on the camera's (or simulation's) clock, seconds.
    """

    depth: np.ndarray
    intrinsics: Intrinsics
    time_s: float

    def __post_init__(self) -> None:
        d = np.asarray(self.depth, dtype=np.float32)
        if d.shape != self.intrinsics.shape:
            raise DepthImageError(f"depth shape {d.shape} != intrinsics (height, width) {self.intrinsics.shape}")
        if d is self.depth:
            d = d.copy()
        d.flags.writeable = False
        object.__setattr__(self, "depth", d)


@runtime_checkable
class DepthCamera(Protocol):
    """What the scanning and active-perception loops need from a camera."""

    @property
    def intrinsics(self) -> Intrinsics: ...

    def capture(self) -> DepthFrame:
        """Take one depth frame now (from wherever the arm holds the camera)."""
        ...
