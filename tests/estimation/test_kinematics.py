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
