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
