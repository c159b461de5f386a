"""Mount: the base on the floor and the camera on the flange, composed as T_a_b @ T_b_c."""

import numpy as np
import pytest

from robot import ConfigurationError, Mount, planar_pose


def test_planar_pose():
    T = planar_pose(1.0, 2.0, np.pi / 2, 0.235)
    np.testing.assert_allclose(T @ [1, 0, 0, 1], [1.0, 3.0, 0.235, 1], atol=1e-12)


def test_camera_in_world_composes_base_flange_and_hand_eye(cyton):
    q = np.array([0.3, 0.2, -0.1, 0.5, 0.1, -0.4, 0.7])
    mount = Mount.on_mobile_base(0.5, -0.2, 0.3, cyton.T_flange_camera_nominal)
    T_world_camera = mount.T_world_camera(cyton.fk(q, "flange"))
    np.testing.assert_allclose(T_world_camera, mount.T_world_base @ cyton.fk(q, "camera_optical"), atol=1e-12)
    assert mount.T_world_base[2, 3] == pytest.approx(0.235)


def test_non_rigid_transforms_are_refused():
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ConfigurationError, match="T_flange_camera is not a rigid transform"):
        Mount(np.eye(4), bad)
    with pytest.raises(ConfigurationError, match="T_world_base must be a finite"):
        Mount(np.eye(3), np.eye(4))
