"""A simulated external motion tracker (the paper's OptiTrack): noisy poses of marker bodies.

Two rigid marker bodies are tracked: one on the flange (``T_flange_marker``, unknown to a
calibration) and one on the calibration board (``T_board_marker``). The tracker reports
``T_tracker_marker`` for each, with independent Gaussian noise (a rotation vector of
``rotation_sigma_rad`` per axis and ``position_sigma_m`` per axis), at its own clock: a
measurement requested at time t carries the time of the tracker's next frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class TrackerConfig(BaseModel):
    """Noise and rate of the tracker (metres, radians, hertz)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    position_sigma_m: float = Field(0.0002, ge=0)
    rotation_sigma_rad: float = Field(math.radians(0.05), ge=0)
    rate_hz: float = Field(120.0, gt=0)


@dataclass(frozen=True, eq=False)
class TrackerSample:
    """One tracker frame: its time and the measured poses of the two marker bodies."""

    time_s: float
    T_tracker_flange_marker: np.ndarray
    T_tracker_board_marker: np.ndarray | None


def _perturb(T: np.ndarray, position_sigma_m: float, rotation_sigma_rad: float, rng: np.random.Generator) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    out = T.copy()
    dR = Rotation.from_rotvec(rotation_sigma_rad * rng.standard_normal(3)).as_matrix()
    out[:3, :3] = dR @ T[:3, :3]
    out[:3, 3] = T[:3, 3] + position_sigma_m * rng.standard_normal(3)
    return out


class SimulatedTracker:
    """Measures the flange's and the board's marker bodies from the true poses.

    Args:
        T_tracker_base: the arm base in the tracker's frame (truth).
        T_flange_marker: the flange marker body on the flange (truth).
        T_base_board: the board in the base frame (truth), or None without a board.
        T_board_marker: the board's marker body on the board (truth), or None.
        config: noise and rate.
        seed: seeds the noise.
    """

    def __init__(
        self,
        T_tracker_base: np.ndarray,
        T_flange_marker: np.ndarray,
        T_base_board: np.ndarray | None = None,
        T_board_marker: np.ndarray | None = None,
        config: TrackerConfig | None = None,
        seed: int = 0,
    ):
        self.T_tracker_base = np.array(T_tracker_base, dtype=np.float64)
        self.T_flange_marker = np.array(T_flange_marker, dtype=np.float64)
        self.T_base_board = None if T_base_board is None else np.array(T_base_board, dtype=np.float64)
        self.T_board_marker = None if T_board_marker is None else np.array(T_board_marker, dtype=np.float64)
        self.config = config or TrackerConfig()
        self._rng = np.random.default_rng(seed)

    def next_frame_time(self, time_s: float) -> float:
        """Time of the tracker's first frame at or after ``time_s``."""
        dt = 1.0 / self.config.rate_hz
        return math.ceil(time_s / dt - 1e-9) * dt

    def measure(self, time_s: float, T_base_flange: np.ndarray) -> TrackerSample:
        """The tracker frame at (or just after) ``time_s``, given the flange's TRUE pose then."""
        c = self.config
        flange = self.T_tracker_base @ np.asarray(T_base_flange, dtype=np.float64) @ self.T_flange_marker
        measured = _perturb(flange, c.position_sigma_m, c.rotation_sigma_rad, self._rng)
        board = None
        if self.T_base_board is not None and self.T_board_marker is not None:
            board = self.T_tracker_base @ self.T_base_board @ self.T_board_marker
            board = _perturb(board, c.position_sigma_m, c.rotation_sigma_rad, self._rng)
        return TrackerSample(self.next_frame_time(time_s), measured, board)

    def truth_dict(self) -> dict:
        return {
            "T_tracker_base": self.T_tracker_base.tolist(),
            "T_flange_marker": self.T_flange_marker.tolist(),
            "T_board_marker": None if self.T_board_marker is None else self.T_board_marker.tolist(),
            "config": self.config.model_dump(),
        }
