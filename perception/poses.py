"""The check every 4 x 4 pose a file gives goes through."""

from __future__ import annotations

import numpy as np


def is_rigid(T) -> bool:
    """Whether ``T`` is a finite 4 x 4 rigid transform: a right-handed rotation (orthonormal to
    1e-6), a translation, and the last row 0 0 0 1."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all() or not np.allclose(T[3], (0, 0, 0, 1)):
        return False
    R = T[:3, :3]
    return bool(np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0)
