"""Time offset between two unsynchronised pose streams, and interpolation."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.errors import DataFormatError
from estimation.poses import exp_se3, pose_error
from estimation.timesync import PoseStream, dedupe, estimate_time_offset, refine_time_offset


def hand_at(t: np.ndarray) -> np.ndarray:
    return np.array(
        [
            exp_se3(
                np.r_[
                    np.sin(0.7 * s) + 0.3 * np.sin(2.3 * s),
                    0.5 * np.cos(1.1 * s),
                    0.2 * np.sin(0.9 * s),
                    0.1 * np.sin(s),
                    0.05 * np.cos(0.5 * s),
                    0.0,
                ]
            )
            for s in t
        ]
    )


def test_offset_recovered_to_a_millisecond() -> None:
    X = exp_se3(np.r_[0.3, 0.2, 0.1, 0.05, 0.0, 0.02])
    t = np.arange(0.0, 30.0, 0.02)  # 50 Hz
    te = np.arange(0.5, 29.5, 1 / 30)  # 30 Hz, 0.137 s behind
    hand = PoseStream(t, hand_at(t))
    eye = PoseStream(te, hand_at(te + 0.137) @ X)
    d = estimate_time_offset(hand, eye)
    assert abs(d - 0.137) < 2e-3
    # the consistency refinement needs the target's pose in the camera: a fixed target at the origin
    T_ct = PoseStream(te, np.linalg.inv(hand_at(te + 0.137) @ X))
    assert abs(refine_time_offset(hand, T_ct, d + 0.02) - 0.137) < 2e-3


def test_interpolation_is_exact_at_samples_and_rejects_outside() -> None:
    t = np.arange(0.0, 2.0, 0.1)
    s = PoseStream(t, hand_at(t))
    e = pose_error(s.interpolate(t[3:4])[0], s.T[3])
    assert e[0] < 1e-12 and e[1] < 1e-9
    with pytest.raises(DataFormatError):
        s.interpolate(np.array([5.0]))


def test_dedupe_drops_repeated_stamps() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3])
    s = dedupe(t, hand_at(t))
    assert len(s.t_s) == 4


def test_a_stream_given_as_lists_works_like_arrays() -> None:
    from estimation.timesync import PoseStream

    stream = PoseStream([0.0, 1.0, 2.0], [np.eye(4)] * 3)
    assert isinstance(stream.t_s, np.ndarray) and stream.T.shape == (3, 4, 4)
    t_mid, speed = stream.angular_speed()
    np.testing.assert_allclose(t_mid, [0.5, 1.5])
    np.testing.assert_allclose(speed, 0.0, atol=1e-12)
