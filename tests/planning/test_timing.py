"""TOPP-RA timing: within the velocity and acceleration limits, from rest to rest, on the path."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planning.timing import TimingConfig, time_path


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trajectory_respects_limits(cyton, seed):
    rng = np.random.default_rng(seed)
    path = np.clip(cyton.random_q(rng, 5) * 0.6, cyton.lower, cyton.upper)
    traj = time_path(path, cyton.velocity_limits, cyton.acceleration_limits)
    t, q = traj.t_s, traj.q
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    a = np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]
    assert np.all(np.abs(v) <= cyton.velocity_limits * 1.001)
    assert np.all(np.abs(a) <= cyton.acceleration_limits * 1.001)
    assert np.allclose(q[0], path[0]) and np.allclose(q[-1], path[-1])
    # From rest to rest: the first and last steps move very little.
    assert np.max(np.abs(v[0])) < 0.05 * np.max(cyton.velocity_limits)
    assert np.max(np.abs(v[-1])) < 0.05 * np.max(cyton.velocity_limits)
    # Close to the checked piecewise-linear path: every sample within 0.02 rad (joint space) of it.
    dense = np.vstack([np.linspace(a, b, 200) for a, b in itertools.pairwise(path)])
    gap = np.min(np.linalg.norm(q[:, None, :] - dense[None], axis=2), axis=1)
    assert gap.max() < 0.02


def test_scaled_limits_slow_the_trajectory(cyton):
    path = np.stack([cyton.neutral_q(), cyton.neutral_q() + 0.5])
    fast = time_path(path, cyton.velocity_limits, cyton.acceleration_limits)
    slow = time_path(
        path, cyton.velocity_limits, cyton.acceleration_limits, TimingConfig(velocity_scale=0.2, acceleration_scale=0.2)
    )
    assert slow.duration_s > 1.5 * fast.duration_s
    assert np.all(slow.max_velocity() <= 0.2 * cyton.velocity_limits * 1.001)


def test_samples_stay_within_the_joint_limits(cyton):
    # A path that runs along a joint limit (as IK solutions clamped there do): the spline would
    # overshoot it; the samples must not.
    path = np.tile(cyton.neutral_q(), (4, 1))
    path[:, 1] = cyton.upper[1]
    path[:, 0] = [0.0, 0.4, 0.2, 0.6]
    path[1:3, 1] -= 0.3
    traj = time_path(path, cyton.velocity_limits, cyton.acceleration_limits, position_limits=(cyton.lower, cyton.upper))
    assert np.all(traj.q <= cyton.upper) and np.all(traj.q >= cyton.lower)
    assert np.all(traj.max_velocity() <= cyton.velocity_limits * 1.001)
