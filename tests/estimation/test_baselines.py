"""OpenCV's hand-eye methods: the argument order is right for every method (exact on exact data)."""

from __future__ import annotations

import numpy as np
import pytest
from synth import make_case

from estimation.baselines import HAND_EYE_METHODS, ROBOT_WORLD_METHODS, opencv_hand_eye
from estimation.errors import NotEnoughViewsError
from estimation.poses import inv, pose_error


@pytest.mark.parametrize("method", HAND_EYE_METHODS + ROBOT_WORLD_METHODS)
def test_opencv_methods_recover_the_hand_eye(method: str) -> None:
    c = make_case(10, seed=3)
    T_cb = np.array([inv(c.T_flange_camera) @ inv(T) @ c.T_base_board for T in c.T_base_flange_true])
    t, r = pose_error(opencv_hand_eye(c.T_base_flange_true, T_cb, method), c.T_flange_camera)
    assert t < 1e-6 and r < 1e-6
    # the swapped (wrong) order gives a wrong answer: the test would catch a mix-up
    t2, _ = pose_error(opencv_hand_eye(inv(c.T_base_flange_true), inv(T_cb), method), c.T_flange_camera)
    assert t2 > 1e-3


def test_opencv_needs_three_views() -> None:
    c = make_case(2, seed=0)
    with pytest.raises(NotEnoughViewsError):
        opencv_hand_eye(c.T_base_flange_true, c.T_base_flange_true, "park")


def test_the_closed_form_start_uses_one_base_placement() -> None:
    from estimation.factors import project
    from estimation.graph import View
    from estimation.handeye import BoardObservations, closed_form_init
    from estimation.poses import exp_se3, inv, pose_error

    rng = np.random.default_rng(0)
    X = exp_se3(np.r_[0.1, -0.2, 0.3, 0.02, 0.01, 0.05])
    T_base_board = exp_se3(np.r_[0.0, 0.0, 0.2, 0.5, 0.0, -0.3])
    T_base_place1 = exp_se3(np.r_[0.0, 0.0, np.radians(30), 0.3, 0.1, 0.0])  # the base moved between views
    g = np.mgrid[0:6, 0:9].T.reshape(-1, 2) * 0.02
    points = np.c_[g, np.zeros(len(g))]
    K = (500.0, 500.0, 320.0, 240.0)
    views = []
    for k in range(12):
        # flange poses whose camera looks at the board from 0.4 m, in the frame of their placement
        T_board_camera = exp_se3(np.r_[rng.normal(0, 0.4, 3), 0.0, 0.0, 0.0])
        T_board_camera[:3, :3] = T_board_camera[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # facing the board
        T_board_camera[:3, 3] = [0.05, 0.05, 0.4]
        T_place = T_base_place1 if k % 2 else np.eye(4)
        T_base_flange = inv(T_place) @ T_base_board @ T_board_camera @ inv(X)
        uv = project(inv(T_board_camera), points, K)
        views.append(View(T_base_flange, np.eye(6), placement=k % 2, corners_uv=uv, corner_ids=np.arange(len(g))))
    X0 = closed_form_init(views, BoardObservations(points, K, tuple(v.corners_uv for v in views)))
    t_err, r_err = pose_error(X0, X)
    assert t_err < 1e-4 and r_err < 1e-4  # exact data, one placement's views: exact (mixed: ~5 cm, 12 deg off)
