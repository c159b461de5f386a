"""iSAM2, views added one by one, against the batch Levenberg-Marquardt solve of the same graph."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.config import GraphConfig
from estimation.errors import InputError
from estimation.graph import Edge, Problem, View, solve
from estimation.incremental import IncrementalGraph
from estimation.poses import exp_se3, inv, pose_error


def _views_and_edges(n: int = 6, seed: int = 3):
    """Cameras on flanges with FK noise, edges between all pairs with relative-pose noise."""
    rng = np.random.default_rng(seed)
    X_true = exp_se3(np.r_[0.1, 0.0, 1.5, 0.05, 0.0, 0.03])
    T_f = [exp_se3(np.r_[rng.normal(0, 0.6, 3), rng.normal(0, 0.3, 3)]) for _ in range(n)]
    T_c = [T @ X_true for T in T_f]
    cov = np.diag(np.r_[[(0.25 * np.pi / 180) ** 2] * 3, [0.0015**2] * 3])
    views = [View(T_base_flange=T @ exp_se3(rng.multivariate_normal(np.zeros(6), cov)), cov_flange=cov) for T in T_f]
    sig = np.r_[[2e-4] * 3, [3e-4] * 3]
    edges = [
        Edge(i, j, inv(T_c[i]) @ T_c[j] @ exp_se3(rng.normal(0, sig)), np.diag(1 / sig**2))
        for j in range(n)
        for i in range(j)
    ]
    X_nominal = X_true @ exp_se3(np.r_[0.02, -0.01, 0.03, 0.005, 0.003, -0.002])
    return views, edges, X_nominal


def test_incremental_agrees_with_batch() -> None:
    views, edges, X_nominal = _views_and_edges()
    cfg = GraphConfig()
    batch = solve(Problem(views=tuple(views), T_flange_camera_nominal=X_nominal, edges=tuple(edges)), cfg)
    inc = IncrementalGraph(X_nominal, cfg)
    for k, v in enumerate(views):
        est = inc.add_view(v, [e for e in edges if e.j == k])
    assert len(est.T_base_camera) == len(views)
    # same minimum: micrometres and microradians apart (iSAM2's relinearisation threshold 1e-3)
    for a, b in zip(est.T_base_camera, batch.T_base_camera, strict=True):
        t, r = pose_error(a, b)
        assert t < 1e-5 and r < 1e-5
    t, r = pose_error(est.T_flange_camera, batch.T_flange_camera)
    assert t < 1e-5 and r < 1e-5
    # and the same uncertainty: marginals within 1 % of the batch ones
    np.testing.assert_allclose(est.cov_hand_eye, batch.cov_hand_eye, rtol=0.01, atol=1e-3 * batch.cov_hand_eye.max())


def test_incremental_rejects_what_it_does_not_model() -> None:
    views, edges, X_nominal = _views_and_edges(3)
    inc = IncrementalGraph(X_nominal)
    with pytest.raises(InputError, match="earlier one"):
        inc.add_view(views[0], [edges[0]])  # edge (0, 1) before view 1 exists
    inc.add_view(views[0])
    with pytest.raises(InputError, match="no board"):
        inc.add_view(View(views[1].T_base_flange, views[1].cov_flange, T_camera_board=np.eye(4)))
