"""Pinhole intrinsics of a depth camera, with presets for the sensors this project meets.

Pixel convention (OpenCV's, ROS's and every calibration tool's): the centre of pixel
column ``u`` is at image coordinate ``x = u``, so pixel ``(u, v)`` looks along
``((u - cx) / fx, (v - cy) / fy, 1)`` in the camera's optical frame (x right, y down,
z forward). With ``cx = (width - 1) / 2`` the optical axis passes through the image
centre. (Open3D's ``create_rays_pinhole`` puts pixel centres at ``u + 0.5`` instead;
this project never mixes the two: the simulator, the checkerboard renderer and
:mod:`perception.depth` all use the convention above.)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from perception.errors import IntrinsicsError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, no distortion).

    Attributes:
        fx, fy: focal lengths, pixels.
        cx, cy: principal point, pixels (pixel ``u``'s centre is at ``x = u``).
        width, height: image size, pixels.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise IntrinsicsError(
                f"intrinsics need finite fx, fy > 0 and finite cx, cy; got fx={self.fx}, "
                f"fy={self.fy}, cx={self.cx}, cy={self.cy}"
            )
        if int(self.width) != self.width or int(self.height) != self.height:
            raise IntrinsicsError(f"image size must be integers; got {self.width}x{self.height}")
        if self.width <= 0 or self.height <= 0:
            raise IntrinsicsError(f"image size must be positive; got {self.width}x{self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def preset(cls, name: str) -> Intrinsics:
        """A named sensor at 640x480: ``xtion``, ``kinect`` (Blensor's Kinect) or ``d405``.

        Raises:
            IntrinsicsError: for an unknown name (the message lists the known ones).
        """
        try:
            return PRESETS[name]
        except KeyError:
            raise IntrinsicsError(f"unknown camera preset {name!r}; presets: {', '.join(sorted(PRESETS))}") from None

    @classmethod
    def from_dict(cls, d: dict) -> Intrinsics:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: d[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})

    def to_dict(self) -> dict:
        return asdict(self)

    def as_matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K (float64), usable with OpenCV as is."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape as numpy orders it: ``(height, width)``."""
        return (self.height, self.width)

    def scaled(self, factor: float) -> Intrinsics:
        """The same camera at ``factor`` times the resolution (pixel centres kept consistent)."""
        if not factor > 0:
            raise IntrinsicsError(f"scale factor must be > 0; got {factor}")
        # pixel centre x = u maps to x' = (u + 0.5) * factor - 0.5
        return Intrinsics(
            self.fx * factor,
            self.fy * factor,
            (self.cx + 0.5) * factor - 0.5,
            (self.cy + 0.5) * factor - 0.5,
            round(self.width * factor),
            round(self.height * factor),
        )


# Xtion / Kinect v1 as ROS's OpenNI2 driver reports them; Blensor's Kinect has a 4.73 mm lens on
# 7.8 um pixels (606.4 px); the D405's 640x480 mode is its 1280x720 stream (fx ~ 645 px) scaled
# to 480 rows and cropped, ~430 px (58 deg vertical field of view): nominal, calibrate a real one.
PRESETS: dict[str, Intrinsics] = {
    "xtion": Intrinsics(570.3, 570.3, 319.5, 239.5, 640, 480),
    "kinect": Intrinsics(4.73e-3 / 7.8e-6, 4.73e-3 / 7.8e-6, 319.5, 239.5, 640, 480),
    "d405": Intrinsics(430.0, 430.0, 319.5, 239.5, 640, 480),
}
