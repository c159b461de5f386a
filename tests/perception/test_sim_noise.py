import math

import numpy as np
import pytest

from perception.sim.noise import BLENSOR_FOCAL_PX, NoiseConfig, apply_noise, depth_sigma_m

PLANE = np.full((480, 640), 1.0, dtype=np.float32)


@pytest.mark.parametrize(("sigma_px", "paper_mm"), [(0.1, 2.2), (0.16, 3.5), (0.19, 4.2)])
def test_blensor_levels_mean_what_they_meant_in_the_paper(sigma_px, paper_mm):
    """Measured depth noise on a plane at 1 m vs the paper's figures (within 10 %)."""
    cfg = NoiseConfig(model="blensor", sigma_px=sigma_px)
    d = apply_noise(PLANE, cfg, np.random.default_rng(0))
    measured_mm = float(np.std(d.astype(np.float64) - 1.0)) * 1e3
    assert abs(measured_mm - paper_mm) / paper_mm < 0.10
    # and the model's own prediction (Gaussian + quantisation) to within 3 %
    assert measured_mm == pytest.approx(float(depth_sigma_m(1.0, cfg)) * 1e3, rel=0.03)


def test_blensor_noise_grows_with_depth_squared():
    cfg = NoiseConfig(model="blensor", sigma_px=0.19)
    s = [np.std(apply_noise(PLANE * z, cfg, np.random.default_rng(1)).astype(np.float64) - z) for z in (0.5, 1.0, 2.0)]
    assert s[1] / s[0] == pytest.approx(4.0, rel=0.1) and s[2] / s[1] == pytest.approx(4.0, rel=0.1)


def test_blensor_disparity_is_quantised_to_an_eighth_of_a_pixel():
    cfg = NoiseConfig(model="blensor", sigma_px=0.19)
    d = apply_noise(PLANE * 1.3, cfg, np.random.default_rng(2))
    disparity = BLENSOR_FOCAL_PX * 0.075 / d.astype(np.float64)
    steps = disparity * 8
    np.testing.assert_allclose(steps, np.round(steps), atol=2e-3)  # float32 depth rounding only


def test_global_noise_is_smooth_with_the_given_spread():
    cfg = NoiseConfig(model="blensor", sigma_px=0.0, quantisation_px=0.0, global_px=0.25)
    d = apply_noise(PLANE, cfg, np.random.default_rng(3)).astype(np.float64)
    disparity = BLENSOR_FOCAL_PX * 0.075 / d
    offset = disparity - BLENSOR_FOCAL_PX * 0.075
    assert np.std(offset) == pytest.approx(0.25, rel=0.05)
    # neighbours nearly agree: the field is smooth, not white
    assert np.std(np.diff(offset, axis=1)) < 0.05 * np.std(offset)


def test_nguyen_axial_noise_at_one_metre():
    cfg = NoiseConfig(model="nguyen")
    d = apply_noise(PLANE, cfg, np.random.default_rng(4), incidence_rad=np.zeros(PLANE.shape))
    expected = 0.0012 + 0.0019 * (1.0 - 0.4) ** 2
    assert np.std(d[d > 0].astype(np.float64) - 1.0) == pytest.approx(expected, rel=0.05)
    steep = float(depth_sigma_m(1.0, cfg, math.radians(75)))
    assert steep > expected + 0.0001 * (math.radians(75) ** 2 / (math.pi / 2 - math.radians(75)) ** 2) * 0.99
    # beyond the maximum incidence there is no return
    d = apply_noise(PLANE, cfg, np.random.default_rng(4), incidence_rad=np.full(PLANE.shape, math.radians(85)))
    assert np.all(d == 0)


def test_nguyen_lateral_noise_moves_edges():
    step = np.ones((480, 640), dtype=np.float32)
    step[:, 320:] = 2.0
    d = apply_noise(step, NoiseConfig(model="nguyen"), np.random.default_rng(5))
    # pixels next to the edge take values from across it, far from it they do not
    assert np.mean(d[:, 319] > 1.5) > 0.1 and np.mean(d[:, 300] > 1.5) == 0.0


def test_noise_is_seeded_and_none_is_identity():
    cfg = NoiseConfig(model="blensor", sigma_px=0.16)
    a = apply_noise(PLANE, cfg, np.random.default_rng(9))
    b = apply_noise(PLANE, cfg, np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(apply_noise(PLANE, NoiseConfig(model="none"), np.random.default_rng(0)), PLANE)
    holes = PLANE.copy()
    holes[10:20, 10:20] = 0
    assert np.all(apply_noise(holes, cfg, np.random.default_rng(0))[10:20, 10:20] == 0)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError):
        NoiseConfig(sigma_px=-0.1)
    with pytest.raises(ValueError):
        NoiseConfig(model="kinect2")
