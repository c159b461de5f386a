"""A checkerboard calibration target: its geometry and its detection in a camera image.

Board frame (OpenCV's object-point convention): the origin is the outer corner of square
(row 0, column 0), x along the columns, y along the rows, z into the board (a board facing
the camera has z pointing away from it). Square (0, 0) is black. The printed squares are
surrounded by a white margin, as ``findChessboardCorners`` needs. The simulator renders it in
:mod:`perception.sim.board`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.camera import Intrinsics
from perception.errors import PerceptionError


@dataclass(frozen=True)
class Checkerboard:
    """A checkerboard of ``rows`` x ``cols`` squares of ``square_m``, with a white ``margin_m``.

    The inner corners (what OpenCV detects) form a ``(rows - 1) x (cols - 1)`` grid. Choose
    ``rows + cols`` odd (e.g. 6 x 9): only then do the two ends of the grid differ in colour,
    so :func:`find_corners` can order the corners without a 180-degree ambiguity.
    """

    rows: int = 6
    cols: int = 9
    square_m: float = 0.025
    margin_m: float = 0.02

    def __post_init__(self) -> None:
        if self.rows < 3 or self.cols < 3:
            raise PerceptionError(f"a checkerboard needs at least 3 x 3 squares; got {self.rows} x {self.cols}")
        if not (self.square_m > 0 and self.margin_m >= 0):
            raise PerceptionError(f"square_m must be > 0 and margin_m >= 0; got {self.square_m}, {self.margin_m}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's ``patternSize``: (inner corners per row, inner corners per column)."""
        return (self.cols - 1, self.rows - 1)

    @property
    def size_m(self) -> tuple[float, float]:
        """Outer size (x, y) including the margin."""
        return (self.cols * self.square_m + 2 * self.margin_m, self.rows * self.square_m + 2 * self.margin_m)

    def object_points(self) -> np.ndarray:
        """Inner corners ``((rows-1)(cols-1), 3)`` in the board frame, in the order of :func:`find_corners`."""
        j, i = np.meshgrid(np.arange(1, self.cols), np.arange(1, self.rows))
        return np.stack((j.ravel() * self.square_m, i.ravel() * self.square_m, np.zeros(j.size)), axis=1)

    def to_dict(self) -> dict:
        return {"rows": self.rows, "cols": self.cols, "square_m": self.square_m, "margin_m": self.margin_m}

    @classmethod
    def from_dict(cls, d: dict) -> Checkerboard:
        return cls(int(d["rows"]), int(d["cols"]), float(d["square_m"]), float(d.get("margin_m", 0.02)))

    def mesh(self, thickness_m: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
        """The board as a thin plate ``(vertices, triangles)`` in the board frame (for depth rendering)."""
        import open3d as o3d

        sx, sy = self.size_m
        m = o3d.geometry.TriangleMesh.create_box(sx, sy, thickness_m)
        v = np.asarray(m.vertices) + np.array([-self.margin_m, -self.margin_m, 0.0])
        return v, np.asarray(m.triangles)


def find_corners(image: np.ndarray, board: Checkerboard, window_px: int = 5) -> np.ndarray | None:
    """The board's inner corners in an 8-bit image, sub-pixel refined, in :meth:`Checkerboard.object_points` order.

    OpenCV may return the grid starting from any corner; the order is fixed here by the
    grid's handedness (the board is seen from its front) and the colour of square (0, 0),
    which is black.

    Args:
        image: ``(H, W)`` uint8.
        board: the target.
        window_px: half-size of ``cornerSubPix``'s search window (keep it below half a square).

    Returns:
        ``(N, 2)`` float64 pixel coordinates (pixel ``u``'s centre at ``u``), or None if the
        board is not found whole.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 2:
        raise PerceptionError(f"find_corners needs an (H, W) uint8 image; got {img.dtype} {img.shape}")
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(img, board.pattern_size, flags=flags)
    if not found:
        return None
    corners = (
        cv2.cornerSubPix(
            img,
            np.ascontiguousarray(corners, dtype=np.float32).reshape(-1, 1, 2),
            (window_px, window_px),
            (-1, -1),
            (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4),
        )
        .reshape(-1, 2)
        .astype(np.float64)
    )
    nc, nr = board.pattern_size
    grid = corners.reshape(nr, nc, 2)
    # seen from its front, the board's x (along a row) turns to its y (down the columns) the way
    # the image's x turns to its y: a mirrored grid from OpenCV has its rows reversed
    ex, ey = grid[0, -1] - grid[0, 0], grid[-1, 0] - grid[0, 0]
    if ex[0] * ey[1] - ex[1] * ey[0] < 0:
        grid = grid[:, ::-1]
    corners = grid.reshape(-1, 2).copy()
    # square (0, 0) is black and lies diagonally outside the first corner; if that square is
    # white the grid starts at the opposite end (a 180-degree turn)
    first, diag = corners[0], corners[nc + 1]
    probe = first + 0.5 * (first - diag)
    pu, pv = np.clip(np.rint(probe).astype(int), 0, [img.shape[1] - 1, img.shape[0] - 1])
    mid = 0.5 * (float(img[img > 0].min()) + float(img.max()))
    if img[pv, pu] > mid:
        corners = corners[::-1].copy()
    return corners


def estimate_board_pose(corners: np.ndarray, board: Checkerboard, intrinsics: Intrinsics) -> np.ndarray:
    """``T_camera_board`` from detected corners by PnP (OpenCV, iterative refinement).

    Raises:
        PerceptionError: if the corner count does not match the board or PnP fails.
    """
    import cv2

    obj = board.object_points()
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if corners.shape[0] != obj.shape[0]:
        raise PerceptionError(f"{corners.shape[0]} corners given; the board has {obj.shape[0]} inner corners")
    ok, rvec, tvec = cv2.solvePnP(obj, corners, intrinsics.as_matrix(), None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise PerceptionError("solvePnP failed on the board's corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, corners, intrinsics.as_matrix(), None, rvec, tvec)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return T
