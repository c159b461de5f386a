"""Scan-to-scan registration on a synthetic non-degenerate scene: the shift is recovered, overlap checked."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.config import IcpConfig
from estimation.errors import RegistrationError
from estimation.icp import ScanSet
from estimation.poses import exp_se3, inv, pose_error


def corner_scene(rng: np.random.Generator, n: int = 30000) -> np.ndarray:
    """Three orthogonal walls and a sphere, in front of the camera (z forward), with 0.5 mm noise."""
    u = rng.uniform(0, 0.3, (n, 2))
    k = rng.integers(0, 4, n)
    p = np.zeros((n, 3))
    p[k == 0] = np.c_[u[k == 0], np.zeros((k == 0).sum())]
    p[k == 1] = np.c_[u[k == 1, 0], np.zeros((k == 1).sum()), u[k == 1, 1]]
    p[k == 2] = np.c_[np.zeros((k == 2).sum()), u[k == 2]]
    d = rng.normal(size=((k == 3).sum(), 3))
    p[k == 3] = 0.1 + 0.04 * d / np.linalg.norm(d, axis=1, keepdims=True)
    p += rng.normal(0, 0.0005, p.shape)
    # the walls seen from a camera 0.5 m away, looking at the corner
    T_cam_scene = exp_se3(np.r_[0.3, -0.4, 0.2, -0.1, -0.1, 0.5])
    return p @ T_cam_scene[:3, :3].T + T_cam_scene[:3, 3]


def test_register_recovers_known_motion_from_a_seed_a_centimetre_off() -> None:
    rng = np.random.default_rng(0)
    target = corner_scene(rng)
    T_target_source = exp_se3(np.r_[0.05, -0.03, 0.02, 0.02, 0.01, -0.015])
    source = corner_scene(np.random.default_rng(1)) @ inv(T_target_source)[:3, :3].T + inv(T_target_source)[:3, 3]
    scans = ScanSet([source, target], IcpConfig(sensor_sigma_m=0.001))
    seed = T_target_source @ exp_se3(np.r_[0.01, -0.01, 0.005, 0.006, -0.005, 0.004])
    r = scans.register(0, 1, seed)
    t, a = pose_error(r.T_target_source, T_target_source)
    assert t < 0.5e-3 and np.degrees(a) < 0.1
    assert r.overlap > 0.8
    # information is positive definite in GTSAM order and says the edge is sub-millimetre
    w = np.linalg.eigvalsh(r.information)
    assert w.min() > 0 and 1 / np.sqrt(w.min()) < 1e-3


def test_disjoint_scans_fail_the_overlap_check() -> None:
    rng = np.random.default_rng(0)
    a = corner_scene(rng)
    b = a + np.array([1.0, 0.0, 0.0])  # a metre away: nothing in common
    scans = ScanSet([a, b], IcpConfig())
    with pytest.raises(RegistrationError, match="overlap"):
        scans.register(0, 1, np.eye(4))


def test_generalized_icp_overlap_is_a_share_of_the_cloud_it_registered() -> None:
    rng = np.random.default_rng(0)
    target = corner_scene(rng)
    T_target_source = exp_se3(np.r_[0.05, -0.03, 0.02, 0.02, 0.01, -0.015])
    source = corner_scene(np.random.default_rng(1)) @ inv(T_target_source)[:3, :3].T + inv(T_target_source)[:3, 3]
    scans = ScanSet([source, target], IcpConfig(sensor_sigma_m=0.001, refine="generalized"))
    r = scans.register(0, 1, T_target_source)
    # the same surfaces, fully overlapping: a share near 1, never above (it was divided by a sparser cloud)
    assert 0.8 < r.overlap <= 1.0
    assert pose_error(r.T_target_source, T_target_source)[0] < 1e-3


def test_a_registration_repeats_bit_for_bit() -> None:
    """The libraries' parallel sums vary in the last bits from call to call; the result must not."""
    from estimation.icp import _repeatable

    rng = np.random.default_rng(3)
    x = rng.normal(size=1000) * 10.0 ** rng.integers(-8, 9, 1000)
    # a last-bits wobble (what a reordered sum gives) leaves the rounded value unchanged
    assert np.array_equal(_repeatable(x * (1 + 4e-16)), _repeatable(x))
    assert np.all(np.abs(_repeatable(x) - x) <= 2.4e-10 * np.abs(x))  # 2^-32 relative at most

    target = corner_scene(rng)
    T_target_source = exp_se3(np.r_[0.02, -0.01, 0.01, 0.01, 0.005, -0.01])
    source = corner_scene(np.random.default_rng(4)) @ inv(T_target_source)[:3, :3].T + inv(T_target_source)[:3, 3]
    scans = ScanSet([source, target], IcpConfig(sensor_sigma_m=0.001))
    runs = [scans.register(0, 1, T_target_source) for _ in range(4)]
    for r in runs[1:]:
        assert np.array_equal(r.T_target_source, runs[0].T_target_source)
        assert np.array_equal(r.information, runs[0].information)
