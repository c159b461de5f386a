import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.board import Checkerboard, estimate_board_pose, find_corners
from perception.camera import Intrinsics
from perception.depth import project_points
from perception.errors import PerceptionError
from perception.sim.board import render_board_image

K = Intrinsics.preset("xtion")
BOARD = Checkerboard(rows=7, cols=10, square_m=0.03)


def _pose(rng, roll_deg=0.0):
    """A board pose facing the camera at 0.45-0.65 m, tilted up to ~30 degrees, centred near the axis."""
    T = np.eye(4)
    tilt = Rotation.from_euler("xy", rng.uniform(-30, 30, 2), degrees=True)
    T[:3, :3] = (tilt * Rotation.from_euler("z", roll_deg + rng.uniform(-20, 20), degrees=True)).as_matrix()
    centre = np.array([BOARD.cols * BOARD.square_m / 2, BOARD.rows * BOARD.square_m / 2, 0.0])
    T[:3, 3] = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(0.45, 0.65)]) - T[:3, :3] @ centre
    return T


def _errors(T_true, T_est):
    dR = T_true[:3, :3].T @ T_est[:3, :3]
    return np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]), np.degrees(Rotation.from_matrix(dR).magnitude())


def test_noise_free_images_give_pnp_within_1mm_and_0_1deg():
    rng = np.random.default_rng(0)
    for k in range(8):
        T = _pose(rng, roll_deg=180.0 * (k % 2))  # also upside down: the corner order must follow
        corners = find_corners(render_board_image(BOARD, K, T), BOARD)
        assert corners is not None, f"pose {k}: board not found"
        t_err, r_err = _errors(T, estimate_board_pose(corners, BOARD, K))
        assert t_err < 1e-3 and r_err < 0.1, f"pose {k}: {t_err * 1e3:.3f} mm, {r_err:.4f} deg"


def test_corners_are_sub_pixel_and_in_object_point_order():
    rng = np.random.default_rng(1)
    T = _pose(rng, roll_deg=180.0)
    corners = find_corners(render_board_image(BOARD, K, T), BOARD)
    uv, _ = project_points(BOARD.object_points() @ T[:3, :3].T + T[:3, 3], K)
    err = np.linalg.norm(corners - uv, axis=1)
    assert err.max() < 0.15 and np.sqrt(np.mean(err**2)) < 0.06


def test_image_noise_still_finds_the_board():
    rng = np.random.default_rng(2)
    T = _pose(rng)
    img = render_board_image(BOARD, K, T, noise_sigma=2.0, rng=np.random.default_rng(0))
    corners = find_corners(img, BOARD)
    t_err, r_err = _errors(T, estimate_board_pose(corners, BOARD, K))
    assert t_err < 2e-3 and r_err < 0.3


def test_board_out_of_view_or_from_behind_is_not_found():
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]  # far off to the side
    assert find_corners(render_board_image(BOARD, K, T), BOARD) is None
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # its back to the camera
    T[:3, 3] = [-0.1, 0.1, 0.5]
    img = render_board_image(BOARD, K, T)
    assert np.all(img == img[0, 0])


def test_geometry_and_validation():
    b = Checkerboard(6, 9, 0.025)
    assert b.pattern_size == (8, 5) and b.object_points().shape == (40, 3)
    np.testing.assert_allclose(b.object_points()[1] - b.object_points()[0], [0.025, 0, 0])
    assert Checkerboard.from_dict(b.to_dict()) == b
    v, _ = b.mesh(0.003)
    np.testing.assert_allclose(v.min(axis=0), [-b.margin_m, -b.margin_m, 0])
    with pytest.raises(PerceptionError):
        Checkerboard(2, 9, 0.025)
    with pytest.raises(PerceptionError, match="corners"):
        estimate_board_pose(np.zeros((3, 2)), b, K)


def test_corner_order_follows_the_board_at_any_roll():
    """OpenCV's grid may start at any corner: the returned order must follow the board itself."""
    board = Checkerboard(6, 9, 0.025)
    centre = np.array([9 * 0.025 / 2, 6 * 0.025 / 2, 0.0])
    for roll in range(0, 360, 45):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xz", [20, roll], degrees=True).as_matrix()
        T[:3, 3] = np.array([0.0, 0.0, 0.5]) - T[:3, :3] @ centre
        corners = find_corners(render_board_image(board, K, T), board)
        uv, _ = project_points(board.object_points() @ T[:3, :3].T + T[:3, 3], K)
        assert np.max(np.linalg.norm(corners - uv, axis=1)) < 0.2, f"roll {roll}"
