"""Small dense kernels for the hot paths of parsing, written without BLAS.

Products with an inner dimension of 3 (points x directions) run in einsum's own loops, not as
BLAS calls: OpenBLAS's threads, woken for them, contend for the cores with Open3D's OpenMP
threads (measured here: a plane search 165 ms with OpenBLAS threads, 31 ms with one thread;
with matmul for them, the normals stage after the plane search took 0.08 s instead of 0.05).
"""

from __future__ import annotations

import numpy as np


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) matrix of dot products of the rows of a (N, 3) and b (M, 3)."""
    # b's columns made rows: einsum's loops then run over contiguous memory (3-8x faster than
    # broadcasting over the columns of (M, 3))
    return np.einsum("nk,km->nm", a, np.ascontiguousarray(b.T))
