"""The graph: exact recovery on noise-free data, error bounds on a small seeded case, observability."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from synth import K, make_case

from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
from estimation.errors import NotEnoughViewsError, NotObservableError
from estimation.graph import Edge, Problem, View, solve
from estimation.handeye import BoardObservations, solve_hand_eye
from estimation.poses import exp_se3, inv, pose_error


def _board(case) -> BoardObservations:
    return BoardObservations(case.points, K, tuple(case.uv), tuple(case.ids))


def test_exact_recovery_noise_free() -> None:
    c = make_case(12, seed=4)
    nominal = c.T_flange_camera @ exp_se3(np.r_[0.03, -0.02, 0.02, 0.01, 0.01, -0.01])
    cov = np.array([np.eye(6) * 1e-10] * 12)
    res = solve_hand_eye(c.T_base_flange_meas, cov, nominal, board=_board(c))
    t, r = pose_error(res.T_flange_camera, c.T_flange_camera)
    assert t < 1e-6 and r < 1e-6  # micrometres and microradians: exact up to LM's tolerance
    assert np.allclose(res.T_base_board, c.T_base_board, atol=1e-6)
    assert max(res.corner_rms_px) < 1e-4


def test_error_bounds_small_seeded_case() -> None:
    # 0.3 px corners, 1 mm / 0.06 deg flange noise: the error stays within 3 marginal sigmas
    rng_errors = []
    for seed in range(3):
        c = make_case(15, pixel_sigma=0.3, pose_sigma_rot=1e-3, pose_sigma_trans=1e-3, seed=seed)
        cfg = CalibrationConfig(graph=GraphConfig(noise=NoiseConfig(corner_sigma_px=0.3)))
        res = solve_hand_eye(c.T_base_flange_meas, c.cov_flange, c.T_flange_camera, board=_board(c), config=cfg)
        t, r = pose_error(res.T_flange_camera, c.T_flange_camera)
        assert t < 1.5e-3 and np.degrees(r) < 0.15
        assert t < 3 * np.linalg.norm(res.std_trans_m) and r < 3 * np.linalg.norm(res.std_rot_rad)
        rng_errors.append(t)
    assert np.median(rng_errors) < 1.0e-3


def test_single_axis_rotations_are_not_observable() -> None:
    c = make_case(10, pixel_sigma=0.1, pose_sigma_rot=1e-4, pose_sigma_trans=1e-4, seed=2, single_axis=True)
    nominal = c.T_flange_camera @ exp_se3(np.r_[0.02, 0.0, 0.0, 0.01, 0.0, 0.0])
    with pytest.raises(NotObservableError, match="NOT observable"):
        solve_hand_eye(c.T_base_flange_meas, c.cov_flange, nominal, board=_board(c))
    res = solve_hand_eye(
        c.T_base_flange_meas,
        c.cov_flange,
        nominal,
        board=_board(c),
        config=CalibrationConfig(raise_if_not_observable=False),
    )
    assert not res.observability.observable
    assert res.observability.rotation_axes == 1
    assert any("translation" in d for d in res.observability.weak_directions)


def test_fewer_than_three_views_rejected() -> None:
    c = make_case(2, seed=0)
    with pytest.raises(NotEnoughViewsError):
        solve_hand_eye(c.T_base_flange_meas, c.cov_flange, c.T_flange_camera, board=_board(c))


def _edge_problem(corrupt: bool, kernel: str) -> np.ndarray:
    """Cameras tied by exact relative-pose edges plus FK priors; optionally one edge 5 cm wrong."""
    rng = np.random.default_rng(7)
    X = exp_se3(np.r_[0.1, 0.0, 1.5, 0.05, 0.0, 0.03])
    T_f = [exp_se3(np.r_[rng.normal(0, 0.6, 3), rng.normal(0, 0.3, 3)]) for _ in range(5)]
    T_c = [T @ X for T in T_f]
    cov = np.diag(np.r_[[(0.25 * np.pi / 180) ** 2] * 3, [0.0015**2] * 3])
    T_meas = [T @ exp_se3(rng.multivariate_normal(np.zeros(6), cov)) for T in T_f]
    info = np.diag(np.r_[[1 / 1e-4**2] * 3, [1 / 2e-4**2] * 3])
    edges = []
    for i in range(5):
        for j in range(i + 1, 5):
            Z = inv(T_c[i]) @ T_c[j]
            if corrupt and (i, j) == (0, 1):
                Z = Z @ exp_se3(np.r_[0, 0, 0, 0.05, 0, 0])
            edges.append(Edge(i, j, Z, info))
    views = tuple(View(T_base_flange=T, cov_flange=cov) for T in T_meas)
    cfg = GraphConfig(noise=NoiseConfig(edge_kernel=kernel))
    sol = solve(
        Problem(views=views, T_flange_camera_nominal=X @ exp_se3(np.r_[0.02, 0, 0, 0.005, 0, 0]), edges=tuple(edges)),
        cfg,
    )
    return np.array(sol.T_base_camera)


def test_robust_edge_kernel_ignores_one_wrong_edge() -> None:
    good = _edge_problem(corrupt=False, kernel="cauchy")
    bad = _edge_problem(corrupt=True, kernel="cauchy")
    shift = np.linalg.norm(good[:, :3, 3] - bad[:, :3, 3], axis=1).max()
    assert shift < 0.5e-3
    # without the robust kernel the same edge drags the cameras by millimetres
    plain = _edge_problem(corrupt=True, kernel="none")
    assert np.linalg.norm(good[:, :3, 3] - plain[:, :3, 3], axis=1).max() > 2e-3


def test_moved_base_placement_is_estimated() -> None:
    # views 0-6 from the first base placement, 7-13 after the base moved (odometry 5 mm / 1 deg off)
    c = make_case(14, seed=5)
    T_base0_base1 = exp_se3(np.r_[0.0, 0.0, 0.4, 0.3, -0.2, 0.0])
    odometry = T_base0_base1 @ exp_se3(np.r_[0.0, 0.0, 0.017, 0.005, 0.0, 0.0])
    placement = np.r_[[0] * 7, [1] * 7]
    T_meas = np.array(
        [T if k == 0 else inv(T_base0_base1) @ T for T, k in zip(c.T_base_flange_true, placement, strict=True)]
    )
    cov = np.array([np.eye(6) * 1e-10] * 14)
    res = solve_hand_eye(
        T_meas, cov, c.T_flange_camera, board=_board(c), placement=placement, T_base_placement=[odometry]
    )
    t, r = pose_error(res.T_flange_camera, c.T_flange_camera)
    assert t < 1e-5 and r < 1e-5  # exact up to LM's tolerance (noise-free data)
    # the cameras of the second placement land where they truly are (in the first base frame)
    T_cam_true = c.T_base_flange_true[7:] @ c.T_flange_camera
    errs = [pose_error(a, b)[0] for a, b in zip(res.T_base_camera[7:], T_cam_true, strict=True)]
    assert max(errs) < 1e-5


def test_a_calibrated_prior_is_not_judged_unobservable() -> None:
    from estimation.observability import check_hand_eye

    prior = np.diag([1e-6] * 3 + [1e-8] * 3)  # a calibration's covariance: the views cannot narrow it
    poses = [np.eye(4), np.eye(4)]
    nothing_learned = check_hand_eye(prior, prior, poses)
    assert not nothing_learned.observable and "NOT observable" in nothing_learned.message
    given = check_hand_eye(prior, prior, poses, calibrated_prior=True)
    assert given.observable and "given by its calibration" in given.message
    assert given.std_ratio == pytest.approx(nothing_learned.std_ratio)


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (lambda b: replace(b, corners_uv=b.corners_uv[:-1]), "board.corners_uv holds 11 entries"),
        (
            lambda b: replace(b, corner_ids=tuple(np.asarray(i) + len(b.points_board) for i in b.corner_ids)),
            "corner ids must be integers in 0..53",
        ),
    ],
)
def test_observations_that_do_not_fit_the_views_are_named(change, named) -> None:
    from estimation.errors import InputError

    c = make_case(12, seed=4)
    with pytest.raises(InputError, match=named):
        solve_hand_eye(c.T_base_flange_meas, c.cov_flange, c.T_flange_camera, board=change(_board(c)))
