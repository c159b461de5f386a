import numpy as np
import pytest

from perception.camera import PRESETS, Intrinsics
from perception.errors import IntrinsicsError


def test_presets_match_the_sensor_facts():
    x = Intrinsics.preset("xtion")
    assert (x.fx, x.fy, x.cx, x.cy, x.width, x.height) == (570.3, 570.3, 319.5, 239.5, 640, 480)
    k = Intrinsics.preset("kinect")
    assert k.fx == pytest.approx(606.4, abs=0.1)  # Blensor: 4.73 mm lens on 7.8 um pixels
    assert set(PRESETS) >= {"xtion", "kinect", "d405"}


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(IntrinsicsError, match="xtion"):
        Intrinsics.preset("kinect2")


@pytest.mark.parametrize("bad", [dict(fx=0.0), dict(fy=-1.0), dict(cx=np.nan), dict(width=0), dict(height=2.5)])
def test_bad_values_are_rejected(bad):
    args = dict(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480) | bad
    with pytest.raises(IntrinsicsError):
        Intrinsics(**args)


def test_matrix_and_dict_round_trip():
    k = Intrinsics.preset("d405")
    K = k.as_matrix()
    assert K.shape == (3, 3) and K[0, 0] == k.fx and K[1, 2] == k.cy and K[2, 2] == 1.0
    assert Intrinsics.from_dict(k.to_dict()) == k


def test_scaled_keeps_pixel_centres_consistent():
    k = Intrinsics.preset("xtion")
    k2 = k.scaled(2.0)
    p = np.array([0.1, -0.05, 0.8])
    u1 = k.fx * p[0] / p[2] + k.cx
    u2 = k2.fx * p[0] / p[2] + k2.cx
    # the same point falls at the same place of the image: (u + 0.5) scales with the pixel grid
    assert (u2 + 0.5) == pytest.approx((u1 + 0.5) * 2.0)
    assert (k2.width, k2.height) == (1280, 960)
