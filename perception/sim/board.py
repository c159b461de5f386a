"""A checkerboard's image as a camera sees it (:mod:`perception.board` holds its geometry and detection).

The image is rendered analytically (ray-plane intersection per sub-pixel sample, box-filtered
``supersample`` x ``supersample``), so edges are anti-aliased like a real lens and sensor would
make them, and sub-pixel corner refinement finds the true corners.
"""

from __future__ import annotations

import numpy as np

from perception.board import Checkerboard
from perception.camera import Intrinsics
from perception.errors import PerceptionError


def render_board_image(
    board: Checkerboard,
    intrinsics: Intrinsics,
    T_camera_board: np.ndarray,
    supersample: int = 4,
    black: float = 25.0,
    white: float = 225.0,
    background: float = 110.0,
    noise_sigma: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """The 8-bit intensity image (IR or grey) of the board seen from the camera.

    Args:
        board: the target.
        intrinsics: the camera (pixel convention of :mod:`perception.camera`).
        T_camera_board: the board's pose in the camera's optical frame.
        supersample: samples per pixel along each axis (box filter).
        black, white, background: intensities of the squares and of everything else.
        noise_sigma: standard deviation of additive Gaussian image noise (needs ``rng``).
        rng: generator for the image noise.

    Returns:
        ``(H, W)`` uint8 image; only the board's front side is drawn (seen from behind it is background).
    """
    s = int(supersample)
    if s < 1:
        raise PerceptionError(f"supersample must be >= 1; got {supersample}")
    T = np.asarray(T_camera_board, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    h, w = intrinsics.shape
    img = np.full((h, w), background, dtype=np.float64)
    # only the pixels the board can cover need sampling: the bounding box of its projected outline
    sx, sy = board.size_m
    m = board.margin_m
    outline = np.array([[-m, -m, 0], [sx - m, -m, 0], [sx - m, sy - m, 0], [-m, sy - m, 0]]) @ R.T + t
    if np.all(outline[:, 2] > 1e-6):
        pu = intrinsics.fx * outline[:, 0] / outline[:, 2] + intrinsics.cx
        pv = intrinsics.fy * outline[:, 1] / outline[:, 2] + intrinsics.cy
        u0, u1 = max(0, int(np.floor(pu.min())) - 1), min(w, int(np.ceil(pu.max())) + 2)
        v0, v1 = max(0, int(np.floor(pv.min())) - 1), min(h, int(np.ceil(pv.max())) + 2)
    else:  # the plane crosses the camera's plane: sample everything
        u0, u1, v0, v1 = 0, w, 0, h
    if u1 <= u0 or v1 <= v0:
        return np.full((h, w), np.uint8(np.clip(round(background), 0, 255)))
    offs = (np.arange(s) + 0.5) / s - 0.5
    u = (np.arange(u0, u1)[:, None] + offs[None, :]).ravel()  # sub-pixel centres
    v = (np.arange(v0, v1)[:, None] + offs[None, :]).ravel()
    x = (u - intrinsics.cx) / intrinsics.fx
    y = (v - intrinsics.cy) / intrinsics.fy
    # ray d = (x, y, 1) meets the plane n . p = n . t at lambda = n.t / n.d; board coords = R^T (lambda d - t)
    n = R[:, 2]
    nd = n[0] * x[None, :] + n[1] * y[:, None] + n[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (n @ t) / nd
        bx = lam * (R[0, 0] * x[None, :] + R[1, 0] * y[:, None] + R[2, 0]) - R[:, 0] @ t
        by = lam * (R[0, 1] * x[None, :] + R[1, 1] * y[:, None] + R[2, 1]) - R[:, 1] @ t
        front = (lam > 0) & (nd > 0)  # the ray enters the board's front face (along board +z)
        on_board = front & (bx >= -m) & (bx <= sx - m) & (by >= -m) & (by <= sy - m)
        ci, cj = np.floor(by / board.square_m), np.floor(bx / board.square_m)
        in_squares = on_board & (ci >= 0) & (ci < board.rows) & (cj >= 0) & (cj < board.cols)
    is_black = in_squares & ((np.nan_to_num(ci) + np.nan_to_num(cj)) % 2 == 0)
    sub = np.where(on_board, np.where(is_black, black, white), background)
    img[v0:v1, u0:u1] = sub.reshape(v1 - v0, s, u1 - u0, s).mean(axis=(1, 3))
    if noise_sigma > 0:
        if rng is None:
            raise PerceptionError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
        img = img + noise_sigma * rng.standard_normal(img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
