"""The batched rotation logarithm behind BatchIK, checked against exp at every angle up to pi."""

import numpy as np
import pytest

from planning.ik_batch import log3_batch


def _exp3(w: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(w).as_matrix()


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, 2.0, np.pi - 1e-4, np.pi - 1e-8, np.pi])
def test_log3_inverts_exp_for_every_axis(angle):
    rng = np.random.default_rng(1)
    axes = np.r_[np.eye(3), [[0, 1, -1], [1, -1, 0], [1, 1, -1], [0, 1, 1]], rng.normal(size=(20, 3))]
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = _exp3(axes * angle)
    w = log3_batch(R)
    np.testing.assert_allclose(_exp3(w), R, atol=1e-7)  # the same rotation back (at pi either sign is)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), angle, atol=1e-7)
