"""An Intel RealSense depth camera (the D405 suits eye-in-hand close range), through Open3D.

Open3D's wheels ship librealsense, so a real camera needs no further package. Depth is aligned
to the colour stream, whose intrinsics the device reports; frames come out in metres with 0 for
no return, as every :class:`~perception.frame.DepthCamera` gives them.
"""

from __future__ import annotations

import numpy as np

from perception.camera import Intrinsics
from perception.errors import CameraUnavailableError, DepthImageError
from perception.frame import DepthFrame


def depth_frame_from_raw(
    depth_raw: np.ndarray, depth_units_per_m: float, intrinsics: Intrinsics, time_s: float
) -> DepthFrame:
    """A :class:`DepthFrame` in metres from a sensor's integer depth image (``units / depth_units_per_m``).

    Raises:
        DepthImageError: ``depth_raw`` is not an unsigned integer image, or the scale is not > 0.
    """
    raw = np.asarray(depth_raw)
    if raw.ndim == 3 and raw.shape[2] == 1:
        raw = raw[:, :, 0]
    if raw.ndim != 2 or raw.dtype.kind != "u":
        raise DepthImageError(f"raw depth must be an (H, W) unsigned integer image; got {raw.shape} {raw.dtype}")
    if not depth_units_per_m > 0:
        raise DepthImageError(f"depth units per metre must be > 0; got {depth_units_per_m}")
    return DepthFrame((raw / depth_units_per_m).astype(np.float32), intrinsics, float(time_s))


class RealSenseCamera:
    """A connected RealSense camera streaming depth; use as a context manager or call :meth:`close`.

    Args:
        serial: the camera's serial number; ``None`` takes the first one connected.
        width, height, fps: the depth and colour stream mode (one the device lists).

    Raises:
        CameraUnavailableError: no camera (or none with ``serial``) is connected, or it refuses
            the mode; the message lists the cameras found.
    """

    def __init__(self, serial: str | None = None, width: int = 640, height: int = 480, fps: int = 30) -> None:
        import open3d as o3d

        found = {d.serial: d.name for d in o3d.t.io.RealSenseSensor.enumerate_devices()}
        listing = ", ".join(f"{name} ({s})" for s, name in found.items()) or "none"
        if not found or (serial is not None and serial not in found):
            wanted = f"RealSense camera {serial!r}" if serial else "a RealSense camera"
            raise CameraUnavailableError(f"{wanted} is not connected; connected: {listing}")
        config = {
            "serial": serial or next(iter(found)),
            "depth_format": "RS2_FORMAT_Z16",
            "depth_resolution": f"{width},{height}",
            "color_format": "RS2_FORMAT_RGB8",
            "color_resolution": f"{width},{height}",
            "fps": str(fps),
        }
        self._sensor = o3d.t.io.RealSenseSensor()
        if not self._sensor.init_sensor(o3d.t.io.RealSenseSensorConfig(config)) or not self._sensor.start_capture():
            raise CameraUnavailableError(f"RealSense {config['serial']} refused {width}x{height} at {fps} fps")
        meta = self._sensor.get_metadata()
        K = np.asarray(meta.intrinsics.intrinsic_matrix, dtype=np.float64)
        self._intrinsics = Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], meta.width, meta.height)
        self._depth_units_per_m = float(meta.depth_scale)

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def capture(self) -> DepthFrame:
        """The next depth frame, stamped with the device's clock (seconds)."""
        rgbd = self._sensor.capture_frame(wait=True, align_depth_to_color=True)
        time_s = self._sensor.get_timestamp() * 1e-6
        return depth_frame_from_raw(rgbd.depth.as_tensor().numpy(), self._depth_units_per_m, self._intrinsics, time_s)

    def close(self) -> None:
        self._sensor.stop_capture()

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
