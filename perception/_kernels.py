"""Small dense kernels for the hot paths of parsing, written without BLAS.

Products with an inner dimension of 3 (points x directions) are cheaper as three broadcast
multiply-adds than as BLAS calls, whose thread start-up dominates at these sizes and which
contend for the cores with Open3D and with other processes (measured here: a plane search
165 ms with OpenBLAS threads, 31 ms with one thread or with these kernels).
"""

from __future__ import annotations

import numpy as np


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) matrix of dot products of the rows of a (N, 3) and b (M, 3)."""
    out = a[:, 0:1] * b[:, 0]
    out += a[:, 1:2] * b[:, 1]
    out += a[:, 2:3] * b[:, 2]
    return out

