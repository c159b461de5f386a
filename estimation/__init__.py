"""Estimation: hand-eye calibration and multi-view alignment in one GTSAM factor graph."""

from estimation.align import AlignmentResult, IncrementalAlignment, align_scans, align_views, fuse
from estimation.baselines import multiway_registration, opencv_hand_eye
from estimation.config import (
    AlignmentConfig,
    CalibrationConfig,
    GraphConfig,
    IcpConfig,
    NoiseConfig,
    ObservabilityConfig,
    SolverConfig,
)
from estimation.errors import (
    DataFormatError,
    EstimationError,
    InputError,
    NotEnoughViewsError,
    NotObservableError,
    RegistrationError,
    SolverError,
)
from estimation.handeye import (
    BoardObservations,
    HandEyeResult,
    TrackerObservations,
    calibrate_hand_eye,
    solve_hand_eye,
)
from estimation.incremental import IncrementalEstimate, IncrementalGraph
from estimation.observability import Observability

__all__ = [
    "AlignmentConfig",
    "AlignmentResult",
    "BoardObservations",
    "CalibrationConfig",
    "DataFormatError",
    "EstimationError",
    "GraphConfig",
    "HandEyeResult",
    "IcpConfig",
    "IncrementalAlignment",
    "IncrementalEstimate",
    "IncrementalGraph",
    "InputError",
    "NoiseConfig",
    "NotEnoughViewsError",
    "NotObservableError",
    "Observability",
    "ObservabilityConfig",
    "RegistrationError",
    "SolverConfig",
    "SolverError",
    "TrackerObservations",
    "align_scans",
    "align_views",
    "calibrate_hand_eye",
    "fuse",
    "multiway_registration",
    "opencv_hand_eye",
    "solve_hand_eye",
]
