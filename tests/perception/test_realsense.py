"""The RealSense camera: raw depth to metres, and a clear error when no camera is connected."""

from __future__ import annotations

import numpy as np
import pytest

from perception import Intrinsics, RealSenseCamera
from perception.errors import CameraUnavailableError, DepthImageError
from perception.realsense import depth_frame_from_raw

K = Intrinsics(430.0, 431.0, 320.2, 241.7, 4, 3)


def test_raw_depth_becomes_metres_with_zero_for_no_return():
    raw = np.array([[0, 1000, 2500, 65535]] * 3, dtype=np.uint16)
    frame = depth_frame_from_raw(raw[:, :, None], 1000.0, K, 12.5)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (3, 4)
    np.testing.assert_allclose(frame.depth[0], [0.0, 1.0, 2.5, 65.535], rtol=1e-7)
    assert frame.time_s == 12.5 and frame.intrinsics == K


@pytest.mark.parametrize(
    ("raw", "scale"),
    [(np.ones((3, 4), np.float32), 1000.0), (np.ones((3, 4), np.int16), 1000.0), (np.ones((3, 4), np.uint16), 0.0)],
)
def test_bad_raw_depth_is_refused(raw, scale):
    with pytest.raises(DepthImageError, match=r"raw depth|units per metre"):
        depth_frame_from_raw(raw, scale, K, 0.0)


def test_raw_depth_must_match_the_intrinsics():
    with pytest.raises(DepthImageError, match="shape"):
        depth_frame_from_raw(np.ones((480, 640), np.uint16), 1000.0, K, 0.0)


def test_no_camera_connected_is_a_clear_error():
    import open3d as o3d

    if o3d.t.io.RealSenseSensor.enumerate_devices():
        pytest.skip("a RealSense camera is connected: this test needs none")
    with pytest.raises(CameraUnavailableError, match="'123' is not connected; connected: none"):
        RealSenseCamera(serial="123")
