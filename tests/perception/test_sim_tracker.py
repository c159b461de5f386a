import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.sim.tracker import SimulatedTracker, TrackerConfig


def _pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    T[:3, 3] = rng.uniform(-1, 1, 3)
    return T


def test_noise_free_tracker_composes_the_true_poses():
    rng = np.random.default_rng(0)
    A, B, C, D, F = (_pose(rng) for _ in range(5))
    tr = SimulatedTracker(A, B, C, D, TrackerConfig(position_sigma_m=0, rotation_sigma_rad=0))
    s = tr.measure(0.3, F)
    np.testing.assert_allclose(s.T_tracker_flange_marker, A @ F @ B, atol=1e-12)
    np.testing.assert_allclose(s.T_tracker_board_marker, A @ C @ D, atol=1e-12)


def test_noise_has_the_configured_spread_and_is_seeded():
    rng = np.random.default_rng(1)
    A, B, F = (_pose(rng) for _ in range(3))
    cfg = TrackerConfig(position_sigma_m=0.0005, rotation_sigma_rad=np.radians(0.1))
    tr = SimulatedTracker(A, B, config=cfg, seed=4)
    truth = A @ F @ B
    samples = [tr.measure(0.0, F).T_tracker_flange_marker for _ in range(3000)]
    dp = np.array([s[:3, 3] - truth[:3, 3] for s in samples])
    dr = np.array([Rotation.from_matrix(s[:3, :3] @ truth[:3, :3].T).as_rotvec() for s in samples])
    assert np.std(dp, axis=0) == pytest.approx([0.0005] * 3, rel=0.1)
    assert np.std(dr, axis=0) == pytest.approx([np.radians(0.1)] * 3, rel=0.1)
    assert np.all(np.abs(dp.mean(axis=0)) < 5e-5)
    again = SimulatedTracker(A, B, config=cfg, seed=4).measure(0.0, F).T_tracker_flange_marker
    np.testing.assert_array_equal(again, samples[0])
    assert tr.measure(0.0, F).T_tracker_board_marker is None  # no board, no board marker


def test_samples_carry_the_tracker_clock():
    tr = SimulatedTracker(np.eye(4), np.eye(4), config=TrackerConfig(rate_hz=100.0))
    assert tr.measure(0.123, np.eye(4)).time_s == pytest.approx(0.13)
    assert tr.measure(0.5, np.eye(4)).time_s == pytest.approx(0.5)
