"""Two unsynchronised pose streams (hand and eye): their time offset, and poses interpolated across.

Rotation speed is invariant to the hand-eye transform (``|omega_hand| = |omega_eye|`` for a rigid
mount), so the offset is where the two streams' angular-speed profiles correlate best; the peak
is refined to a fraction of the grid step by a parabola.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from estimation.errors import DataFormatError
from estimation.poses import inv, rotation_angle


@dataclass(frozen=True)
class PoseStream:
    """Time-stamped poses: ``t_s`` (K,) increasing, ``T`` (K, 4, 4)."""

    t_s: np.ndarray
    T: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        T = np.asarray(self.T, dtype=np.float64)
        if t.ndim != 1 or T.shape != (len(t), 4, 4) or len(t) < 3:
            raise DataFormatError(f"a pose stream needs K >= 3 times and (K, 4, 4) poses, got {t.shape}, {T.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(T))):
            raise DataFormatError("pose stream times and poses must be finite")
        if np.any(np.diff(t) <= 0):
            raise DataFormatError("pose stream times must increase strictly (drop duplicate samples first)")
        object.__setattr__(self, "t_s", t)  # the arrays, whatever sequences were given
        object.__setattr__(self, "T", T)

    @cached_property
    def _slerp(self):
        from scipy.spatial.transform import Rotation, Slerp

        return Slerp(self.t_s, Rotation.from_matrix(self.T[:, :3, :3]))

    def interpolate(self, t_s: np.ndarray) -> np.ndarray:
        """Poses at ``t_s`` (inside the stream's span): SLERP on rotation, linear on translation."""
        t_s = np.asarray(t_s, dtype=np.float64)
        if t_s.min() < self.t_s[0] or t_s.max() > self.t_s[-1]:
            raise DataFormatError("interpolation times outside the stream's span")
        out = np.tile(np.eye(4), (len(t_s), 1, 1))
        out[:, :3, :3] = self._slerp(t_s).as_matrix()
        for k in range(3):
            out[:, k, 3] = np.interp(t_s, self.t_s, self.T[:, k, 3])
        return out

    def angular_speed(self) -> tuple[np.ndarray, np.ndarray]:
        """(midpoint times, rotation speed rad/s) between consecutive samples."""
        rel = inv(self.T[:-1]) @ self.T[1:]
        dt = np.diff(self.t_s)
        return 0.5 * (self.t_s[:-1] + self.t_s[1:]), rotation_angle(rel[:, :3, :3]) / dt


def dedupe(t_s: np.ndarray, T: np.ndarray) -> PoseStream:
    """A stream from raw samples, dropping repeated time stamps (keeps the first)."""
    t_s = np.asarray(t_s, dtype=np.float64)
    order = np.argsort(t_s, kind="stable")
    t_s, T = t_s[order], np.asarray(T)[order]
    keep = np.r_[True, np.diff(t_s) > 0]
    return PoseStream(t_s[keep], T[keep])


def estimate_time_offset(
    hand: PoseStream, eye: PoseStream, max_offset_s: float = 1.0, grid_s: float = 0.005, smooth_s: float = 0.05
) -> float:
    """Offset ``d`` such that the eye's sample at time t matches the hand's at ``t + d``, seconds.

    Args:
        hand, eye: the two streams (any frames: only rotation speeds are compared).
        max_offset_s: search range +- this.
        grid_s: resampling step of the speed profiles.
        smooth_s: width of the moving average that tames differentiation noise.
    """
    th, wh = hand.angular_speed()
    te, we = eye.angular_speed()
    t0, t1 = max(th[0], te[0]), min(th[-1], te[-1])
    if t1 - t0 < 4 * max_offset_s:
        raise DataFormatError(f"the streams overlap {t1 - t0:.2f} s, too little for offsets up to {max_offset_s} s")
    grid = np.arange(th[0], th[-1], grid_s)
    k = max(1, round(smooth_s / grid_s))
    box = np.ones(k) / k
    h = np.convolve(np.interp(grid, th, wh), box, mode="same")
    lags = np.arange(-int(max_offset_s / grid_s), int(max_offset_s / grid_s) + 1)
    eg = np.arange(t0 + max_offset_s, t1 - max_offset_s, grid_s)
    e = np.convolve(np.interp(eg, te, we), box, mode="same")
    e = (e - e.mean()) / (e.std() + 1e-12)
    # correlation of the eye's profile with the hand's shifted by each lag (vectorised over lags)
    idx = np.searchsorted(grid, eg[0]) + lags[:, None] + np.arange(len(eg))[None, :]
    idx = np.clip(idx, 0, len(grid) - 1)
    hs = h[idx]
    hs = (hs - hs.mean(axis=1, keepdims=True)) / (hs.std(axis=1, keepdims=True) + 1e-12)
    c = (hs * e).mean(axis=1)
    j = int(np.argmax(c))
    frac = 0.0
    if 0 < j < len(c) - 1:
        den = c[j - 1] - 2 * c[j] + c[j + 1]
        frac = 0.5 * (c[j - 1] - c[j + 1]) / den if den != 0 else 0.0
    return float((lags[j] + frac) * grid_s + (grid[np.searchsorted(grid, eg[0])] - eg[0]))


def implied_target_scatter_m(
    T_base_hand: np.ndarray, T_flange_camera: np.ndarray, T_camera_target: np.ndarray
) -> float:
    """RMS distance of the implied target positions ``T_base_hand X T_camera_target`` from their mean, m."""
    p = (T_base_hand @ T_flange_camera @ T_camera_target)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def refine_time_offset(
    hand: PoseStream,
    T_camera_target: PoseStream,
    offset_s: float,
    span_s: float = 0.06,
    step_s: float = 0.002,
    stride: int = 20,
) -> float:
    """Refine a time offset by the consistency it gives: the implied target's scatter, minimised.

    For each offset on a grid around ``offset_s`` the hand stream is interpolated at the target's
    times, OpenCV's Park hand-eye is solved on every ``stride``-th sample, and the implied target
    positions' scatter measured; the best grid point is refined by a parabola. The speed correlation
    of :func:`estimate_time_offset` finds the right basin; this finds the bottom (a wrong offset
    turns motion into apparent target motion).

    Args:
        hand: ``T_base_hand`` stream.
        T_camera_target: the target's pose in the camera, stream.
        offset_s: starting offset (target time + offset = hand time).
    """
    from estimation.baselines import opencv_hand_eye

    offsets = offset_s + np.arange(-span_s, span_s + 1e-12, step_s)
    cost = []
    for d in offsets:  # a few dozen solves: not a hot path
        t = T_camera_target.t_s + d
        ok = np.flatnonzero((t > hand.t_s[0]) & (t < hand.t_s[-1]))[::stride]
        Th = hand.interpolate(t[ok])
        X = opencv_hand_eye(Th, T_camera_target.T[ok], "park")
        cost.append(implied_target_scatter_m(Th, X, T_camera_target.T[ok]))
    cost = np.array(cost)
    j = int(np.argmin(cost))
    frac = 0.0
    if 0 < j < len(cost) - 1:
        den = cost[j - 1] - 2 * cost[j] + cost[j + 1]
        frac = 0.5 * (cost[j - 1] - cost[j + 1]) / den if den > 0 else 0.0
    return float(offsets[j] + frac * step_s)
