import math

import numpy as np
import pytest

from perception.errors import PerceptionError
from perception.views import look_at, rotation_angle, sample_view_poses, select_views


def test_look_at_is_an_optical_frame_aimed_at_the_target():
    T = look_at([0.2, 0.1, 0.5], [0.4, 0.0, 0.0])
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    d = np.array([0.4, 0.0, 0.0]) - T[:3, 3]
    np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d))
    assert -R[2, 1] > 0  # image up (-y) points up in the world
    rolled = look_at([0.2, 0.1, 0.5], [0.4, 0.0, 0.0], roll_rad=0.3)
    np.testing.assert_allclose(rolled[:3, 2], R[:, 2])
    assert rotation_angle(R, rolled[:3, :3]) == pytest.approx(0.3)
    with pytest.raises(PerceptionError):
        look_at([0, 0, 1], [0, 0, 0])  # straight down with up = z


def test_sampled_views_look_at_the_target_from_the_shell():
    target = np.array([0.3, 0.0, -0.2])
    C = sample_view_poses(target, 200, np.random.default_rng(0), distance_m=(0.4, 0.5))
    d = target - C[:, :3, 3]
    dist = np.linalg.norm(d, axis=1)
    assert np.all((dist >= 0.4 - 1e-12) & (dist <= 0.5 + 1e-12))
    np.testing.assert_allclose(np.einsum("ki,ki->k", C[:, :3, 2], d / dist[:, None]), 1.0, atol=1e-12)
    assert np.all(C[:, 2, 3] > target[2])  # from above


def test_selection_is_reachable_and_diverse():
    target = np.array([0.3, 0.0, -0.2])
    C = sample_view_poses(target, 60, np.random.default_rng(1))

    def reach(T, q_seed):  # a toy arm: reaches what is within 0.5 m of its base
        return T[:3, 3].copy() if np.linalg.norm(T[:3, 3]) < 0.5 else None

    views = select_views(C, reach, 6)
    assert len(views) == 6
    assert all(np.linalg.norm(v.T_base_camera[:3, 3]) < 0.5 for v in views)
    angles = [
        rotation_angle(a.T_base_camera[:3, :3], b.T_base_camera[:3, :3]) for a in views for b in views if a is not b
    ]
    assert min(angles) > math.radians(5)
    with pytest.raises(PerceptionError, match="reachable"):
        select_views(C, lambda T, q: None, 2)
