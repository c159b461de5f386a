"""FK covariance against the robot: a joint perturbation moves the flange by J dq in GTSAM's tangent."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.kinematics import flange_poses
from estimation.poses import inv, log_se3

robot_mod = pytest.importorskip("robot")


@pytest.fixture(scope="module")
def cyton():
    return robot_mod.load_robot("cyton")


def test_fk_covariance_is_first_order_propagation(cyton) -> None:
    rng = np.random.default_rng(0)
    q = cyton.random_q(rng)
    T, cov = flange_poses(cyton, q[None], 1e-3)
    # Monte Carlo of the tangent of T(q)^-1 T(q + dq) matches J Sigma J^T
    dQ = rng.normal(0, 1e-3, (2000, cyton.nq))
    T2 = cyton.fk_batch(q + dQ, "flange")
    xi = np.array([log_se3(inv(T[0]) @ t) for t in T2])
    emp = np.cov(xi.T)
    scale = np.sqrt(np.outer(np.diag(cov[0]), np.diag(cov[0])))
    assert np.abs(emp - cov[0]).max() / scale.max() < 0.1


def test_encoder_zero_hand_eye_sees_the_cameras_the_readings_see(cyton) -> None:
    """A zero offset d of the last joint is a turn of the hand-eye: FK(q + d e_last) X0 = FK(q) X for every q."""
    from estimation.errors import InputError
    from estimation.kinematics import hand_eye_at_encoder_zero

    rng = np.random.default_rng(3)
    X = cyton.T_flange_camera_nominal
    d = rng.normal(0, np.radians(0.5), cyton.nq)
    X0 = hand_eye_at_encoder_zero(cyton, X, d)
    assert np.degrees(np.arccos((np.trace(X0[:3, :3].T @ X[:3, :3]) - 1) / 2)) == pytest.approx(
        np.degrees(abs(d[-1])), abs=1e-6
    )
    Q = np.array([cyton.random_q(rng) for _ in range(20)])
    Q_read = Q.copy()
    Q_read[:, -1] += d[-1]
    np.testing.assert_allclose(cyton.fk_batch(Q_read, "flange") @ X0, cyton.fk_batch(Q, "flange") @ X, atol=1e-12)
    with pytest.raises(InputError, match="joint_offset_rad"):
        hand_eye_at_encoder_zero(cyton, X, d[:3])
    # a frame the last joint does not move: its offset changes nothing
    np.testing.assert_allclose(hand_eye_at_encoder_zero(cyton, X, d, frame="base_link"), X, atol=1e-15)
