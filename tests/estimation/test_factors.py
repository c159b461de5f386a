"""Factor Jacobians against central finite differences, and the FK covariance's frame order."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from estimation.factors import (
    board_corners_factor,
    composed_pose_factor,
    fk_pose_covariance,
    pose_sigmas,
    project,
)
from estimation.poses import exp_se3, from_pose3, inv, to_pose3

X, Y, Z = (gtsam.symbol_shorthand.X, gtsam.symbol_shorthand.Y, gtsam.symbol_shorthand.Z)


def random_pose(rng: np.random.Generator, scale_m: float = 0.5) -> np.ndarray:
    return exp_se3(np.r_[rng.normal(0, 1.0, 3), rng.normal(0, scale_m, 3)])


def numerical_jacobians(factor: gtsam.CustomFactor, values: gtsam.Values, eps: float = 1e-6) -> list:
    Hs = []
    for key in factor.keys():
        pose = values.atPose3(key)
        cols = []
        for i in range(6):
            d = np.zeros(6)
            d[i] = eps
            vp, vm = gtsam.Values(values), gtsam.Values(values)
            vp.update(key, pose.retract(d))
            vm.update(key, pose.retract(-d))
            cols.append((factor.unwhitenedError(vp) - factor.unwhitenedError(vm)) / (2 * eps))
        Hs.append(np.stack(cols, axis=1))
    return Hs


def analytic_jacobians(factor: gtsam.CustomFactor, values: gtsam.Values) -> list:
    # linearize() whitens by the noise model; with unit sigmas it is the raw Jacobian.
    lin = factor.linearize(values)
    A, _ = lin.jacobian()
    n = [values.atPose3(k).dim() for k in factor.keys()]
    return np.split(A, np.cumsum(n)[:-1], axis=1)


@pytest.mark.parametrize("with_z", [False, True])
def test_composed_pose_factor_jacobians(with_z: bool) -> None:
    rng = np.random.default_rng(1)
    values = gtsam.Values()
    for k in (X(0), Y(0), Z(0)):
        values.insert(k, to_pose3(random_pose(rng)))
    T_z = random_pose(rng) if with_z else None
    f = composed_pose_factor(X(0), Y(0), Z(0), pose_sigmas(1.0, 1.0), T_z)
    for Ha, Hn in zip(analytic_jacobians(f, values), numerical_jacobians(f, values), strict=True):
        np.testing.assert_allclose(Ha, Hn, atol=1e-6)


def test_composed_pose_factor_zero_at_truth() -> None:
    rng = np.random.default_rng(2)
    A, B, Zm = random_pose(rng), random_pose(rng), random_pose(rng)
    C = A @ B @ inv(Zm)
    values = gtsam.Values()
    for k, T in ((X(0), A), (Y(0), B), (Z(0), C)):
        values.insert(k, to_pose3(T))
    f = composed_pose_factor(X(0), Y(0), Z(0), pose_sigmas(1.0, 1.0), Zm)
    assert np.abs(f.unwhitenedError(values)).max() < 1e-10


def board_case(rng: np.random.Generator):
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(4)), -1).reshape(-1, 2) * 0.03
    points = np.c_[grid, np.zeros(len(grid))]
    T_base_board = random_pose(rng)
    # camera 0.4 m in front of the board, looking at it
    T_board_camera = exp_se3(np.r_[np.pi + rng.normal(0, 0.2), rng.normal(0, 0.2), rng.normal(0, 0.2), 0.07, 0.05, 0.0])
    T_board_camera[:3, 3] += T_board_camera[:3, :3] @ np.array([0.0, 0.0, -0.4])
    T_base_camera = T_base_board @ T_board_camera
    K = (600.0, 610.0, 320.0, 240.0)
    return points, T_base_board, T_base_camera, K


def test_board_corners_factor_jacobians_and_zero_at_truth() -> None:
    rng = np.random.default_rng(3)
    points, T_base_board, T_base_camera, K = board_case(rng)
    uv = project(inv(T_base_camera) @ T_base_board, points, K)
    assert np.all(points @ (inv(T_base_camera) @ T_base_board)[:3, :3].T[:, 2] > -1)  # sanity of the case
    noise = gtsam.noiseModel.Isotropic.Sigma(2 * len(uv), 1.0)
    f = board_corners_factor(X(0), Y(0), points, uv, K, noise)
    values = gtsam.Values()
    values.insert(X(0), to_pose3(T_base_camera))
    values.insert(Y(0), to_pose3(T_base_board))
    assert np.abs(f.unwhitenedError(values)).max() < 1e-9
    # Jacobians away from the solution too
    values.update(X(0), to_pose3(T_base_camera @ exp_se3(rng.normal(0, 0.01, 6))))
    for Ha, Hn in zip(analytic_jacobians(f, values), numerical_jacobians(f, values), strict=True):
        np.testing.assert_allclose(Ha, Hn, rtol=1e-5, atol=1e-4)  # pixels per unit tangent: ~1e3 scale


def test_fk_covariance_order_matches_gtsam_tangent() -> None:
    # A Jacobian that maps joint 0 to pure local x-translation and joint 1 to local z-rotation.
    J = np.zeros((6, 2))
    J[0, 0] = 1.0  # Pinocchio rows: [vx vy vz wx wy wz]
    J[5, 1] = 1.0
    cov = fk_pose_covariance(J, np.array([0.01, 0.02]))
    assert cov[3, 3] == pytest.approx(1e-4, rel=1e-6)  # GTSAM: translation x is index 3
    assert cov[2, 2] == pytest.approx(4e-4, rel=1e-6)  # rotation z is index 2
    # and first-order propagation is right: perturbing the pose by J dq in GTSAM's order
    T = exp_se3(np.r_[0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
    dq = np.array([0.001, 0.0])
    xi = np.r_[(J @ dq)[3:], (J @ dq)[:3]]
    T2 = T @ exp_se3(xi)
    np.testing.assert_allclose(inv(T) @ T2 @ np.array([0, 0, 0, 1.0]), [0.001, 0, 0, 1], atol=1e-12)
    assert from_pose3(to_pose3(T)).shape == (4, 4)
