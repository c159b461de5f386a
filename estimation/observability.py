"""Is the hand-eye determined by the data? Read from its marginal against its prior, and from the motions.

A weak prior keeps the graph solvable when the views cannot fix the hand-eye (for example rotations
about one axis only: the translation along that axis is then free). The marginal covariance shows
it: in the directions the data did not constrain, the posterior is as wide as the prior.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimation.config import ObservabilityConfig
from estimation.poses import inv, log_se3

_NAMES = (
    "rotation about x",
    "rotation about y",
    "rotation about z",
    "translation along x",
    "translation along y",
    "translation along z",
)


@dataclass(frozen=True)
class Observability:
    """Verdict on the hand-eye.

    Attributes:
        observable: every direction learned from the data (std ratio <= the configured maximum).
        std_ratio: (6,) posterior/prior standard-deviation ratios along the principal directions
            (prior-whitened), sorted descending: 1 = nothing learned, 0 = exactly determined.
        weak_directions: the unconstrained directions in words (the dominant tangent component).
        rotation_axes: number of non-parallel rotation axes among the relative flange motions.
        message: a sentence for the user.
    """

    observable: bool
    std_ratio: tuple[float, ...]
    weak_directions: tuple[str, ...]
    rotation_axes: int
    message: str


def rotation_axes(T_base_flange: Sequence[np.ndarray], min_rotation_rad: float) -> int:
    """How many non-parallel axes (0, 1, 2 or 3) the relative flange rotations turn about (flange frame)."""
    T = np.asarray(T_base_flange)
    if len(T) < 2:
        return 0
    i, j = np.triu_indices(len(T), 1)
    rel = inv(T[i]) @ T[j]
    w = np.array([log_se3(D)[:3] for D in rel])  # few views: a short loop over pairs, not a hot path
    ang = np.linalg.norm(w, axis=1)
    w = w[ang > min_rotation_rad] / ang[ang > min_rotation_rad, None]
    if len(w) == 0:
        return 0
    s = np.linalg.svd(w, compute_uv=False)
    # axes 5 degrees apart count as different (sin 5 deg ~ 0.087)
    return int(np.sum(s / s[0] > 0.087))


def check_hand_eye(
    cov_posterior: np.ndarray,
    cov_prior: np.ndarray,
    T_base_flange: Sequence[np.ndarray],
    config: ObservabilityConfig | None = None,
    calibrated_prior: bool = False,
) -> Observability:
    """Judge the hand-eye's observability from its marginal covariance (GTSAM tangent order).

    With ``calibrated_prior`` (the prior is a calibration's covariance, or the hand-eye is held
    fixed) the hand-eye is determined whatever the views: the data cannot narrow a prior that is
    already tight, so the ratio is reported but no verdict drawn from it.
    """
    config = config or ObservabilityConfig()
    L = np.linalg.cholesky(cov_prior)
    Li = np.linalg.inv(L)
    S = Li @ cov_posterior @ Li.T
    lam, V = np.linalg.eigh(0.5 * (S + S.T))
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    ratio = np.sqrt(np.clip(lam, 0.0, None))
    weak = []
    for r, v in zip(ratio, V.T, strict=True):
        if r > config.max_std_ratio:
            d = L @ v
            d = d / np.r_[np.sqrt(np.diag(cov_prior))]  # compare components in prior units
            weak.append(_NAMES[int(np.argmax(np.abs(d)))])
    axes = rotation_axes(T_base_flange, config.min_rotation_rad)
    if calibrated_prior:
        msg = f"hand-eye given by its calibration (std <= {ratio.max():.2f} x its prior): not judged from these views"
        return Observability(True, tuple(float(r) for r in ratio), (), axes, msg)
    observable = not weak
    if observable:
        msg = f"hand-eye observable: marginal std <= {ratio.max():.2f} x prior in every direction"
    else:
        msg = (
            f"hand-eye NOT observable from these views: {', '.join(weak)} learned little "
            f"(std {ratio.max():.2f} x prior); the flange rotated about {axes} non-parallel axis(es), "
            "need >= 2: add views rotated about another axis"
        )
    return Observability(observable, tuple(float(r) for r in ratio), tuple(weak), axes, msg)
