"""Joint zero offsets as an unknown: the factor's Jacobians, and recovery from exact relative camera poses."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from estimation.factors import joint_offset_factor, pose_sigmas
from estimation.graph import Edge, Problem, View, solve
from estimation.kinematics import flange_poses
from estimation.poses import exp_se3, inv, pose_error, to_pose3

robot_mod = pytest.importorskip("robot")
Fk, Dk, Pk = gtsam.symbol_shorthand.F, gtsam.symbol_shorthand.D, gtsam.symbol_shorthand.P


@pytest.fixture(scope="module")
def cyton():
    return robot_mod.load_robot("cyton")


def _numerical(factor: gtsam.CustomFactor, values: gtsam.Values, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for key in factor.keys():
        if key == Dk(0):
            x = values.atVector(key)
            steps = [(x + d, x - d) for d in np.eye(len(x)) * eps]
        else:
            x = values.atPose3(key)
            steps = [(x.retract(d), x.retract(-d)) for d in np.eye(6) * eps]
        for plus, minus in steps:
            vp, vm = gtsam.Values(values), gtsam.Values(values)
            vp.update(key, plus)
            vm.update(key, minus)
            cols.append((factor.unwhitenedError(vp) - factor.unwhitenedError(vm)) / (2 * eps))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("with_placement", [False, True])
def test_joint_offset_factor_jacobians(cyton, with_placement: bool) -> None:
    rng = np.random.default_rng(4)
    q = cyton.random_q(rng)
    delta = rng.normal(0, 0.01, cyton.nq)
    values = gtsam.Values()
    values.insert(Fk(0), to_pose3(cyton.fk(q - delta, "flange") @ exp_se3(rng.normal(0, 0.1, 6))))
    values.insert(Dk(0), delta)
    key_p = None
    if with_placement:
        key_p = Pk(1)
        values.insert(key_p, to_pose3(exp_se3(rng.normal(0, 0.5, 6))))
    f = joint_offset_factor(Fk(0), Dk(0), cyton, q, pose_sigmas(1.0, 1.0), key_placement=key_p)
    A, _ = f.linearize(values).jacobian()  # unit sigmas: the raw Jacobian
    np.testing.assert_allclose(A, _numerical(f, values), atol=1e-7)


def test_joint_offset_factor_zero_at_truth(cyton) -> None:
    rng = np.random.default_rng(5)
    q, delta = cyton.random_q(rng), rng.normal(0, 0.01, cyton.nq)
    values = gtsam.Values()
    values.insert(Fk(0), to_pose3(cyton.fk(q - delta, "flange")))
    values.insert(Dk(0), delta)
    f = joint_offset_factor(Fk(0), Dk(0), cyton, q, pose_sigmas(1.0, 1.0))
    assert np.abs(f.unwhitenedError(values)).max() < 1e-10


def test_offsets_recovered_from_relative_camera_poses(cyton) -> None:
    """Noise-free views whose readings carry zero offsets; exact camera-to-camera edges.

    The offsets of joints 2..7 change the relative camera poses and are recovered; the first
    joint's (about the base's vertical) turns every camera alike, so scans cannot see it: its
    marginal stays at the prior and the graph says so rather than inventing a value.
    """
    rng = np.random.default_rng(6)
    n = 10
    Q_true = cyton.random_q(rng, n) * 0.7
    delta = np.radians(rng.normal(0, 0.2, cyton.nq))
    Q_meas = Q_true + delta
    X = cyton.T_flange_camera_nominal
    T_cam = cyton.fk_batch(Q_true, "flange") @ X
    T_meas, cov = flange_poses(cyton, Q_meas, 1e-6)
    views = tuple(
        View(T_base_flange=T, cov_flange=c, q_measured=q) for T, c, q in zip(T_meas, cov, Q_meas, strict=True)
    )
    info = np.eye(6) * 1e12
    edges = tuple(Edge(i, j, inv(T_cam[i]) @ T_cam[j], info) for i in range(n) for j in range(i + 1, n))
    # the hand-eye known (held): then the last joint's offset is no longer absorbed by it
    sol = solve(Problem(views=views, T_flange_camera_nominal=X, edges=edges, estimate_hand_eye=False, kinematics=cyton))
    np.testing.assert_allclose(sol.joint_offsets[1:], delta[1:], atol=1e-5)  # rad: exact up to LM's tolerance
    std = np.sqrt(np.diag(sol.cov_joint_offsets))
    assert std[0] > 0.9 * np.radians(0.1)  # the prior's 0.1 deg: not observable from scans
    assert np.all(std[1:] < 0.05 * np.radians(0.1))  # learned (the floor is the camera tie's 1e-4 sigma)
    # relative camera poses then agree with the truth; the absolute ones are off by joint 1's offset only
    rel = [
        pose_error(inv(sol.T_base_camera[0]) @ a, inv(T_cam[0]) @ b)
        for a, b in zip(sol.T_base_camera, T_cam, strict=True)
    ]
    assert max(e[0] for e in rel) < 1e-6


def test_board_calibration_estimates_the_offsets(cyton) -> None:
    """Board views from an arm whose encoders read 0.3 deg off per joint (projected corners, 0.1 px).

    Treated as noise the offsets bias the hand-eye; as unknowns they are recovered (joints 2..6:
    joint 1 turns the board's pose alike and stays at its prior) and the hand-eye with them. The last
    joint's offset is a constant turn of the flange, which the free hand-eye absorbs exactly: it is
    held at zero (here it is zero).
    """
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
    from estimation.handeye import BoardObservations, solve_hand_eye
    from tools.sim_estimation import board_session

    delta = np.radians(np.array([0.3, -0.3, 0.3, 0.3, -0.3, 0.3, 0.0]))
    s = board_session(
        cyton, n_views=15, encoder_noise_rad=1e-5, joint_offset_rad=delta, corner_sigma_px=0.1, seed=1, rendered=False
    )
    T, cov = flange_poses(cyton, s.Q_measured, np.radians(0.05))
    board = BoardObservations(s.points_board, s.intrinsics, s.corners_uv)
    noise = NoiseConfig(corner_sigma_px=0.1, encoder_sigma_rad=np.radians(0.05), joint_offset_rad=np.radians(0.5))
    cfg = CalibrationConfig(graph=GraphConfig(noise=noise))
    plain = solve_hand_eye(T, cov, s.T_flange_camera_nominal, board=board, config=cfg)
    est = solve_hand_eye(
        T, cov, s.T_flange_camera_nominal, board=board, config=cfg, joint_readings=s.Q_measured, kinematics=cyton
    )
    t_plain, _ = pose_error(plain.T_flange_camera, s.T_flange_camera_true)
    t, r = pose_error(est.T_flange_camera, s.T_flange_camera_true)
    assert t < 0.3e-3 and np.degrees(r) < 0.03
    assert t < 0.5 * t_plain
    np.testing.assert_allclose(est.joint_offsets[1:], delta[1:], atol=np.radians(0.02))
    assert abs(est.joint_offsets[-1]) < 1e-6
