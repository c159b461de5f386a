"""SimulatedArm: moves within the velocity limits, reports like real encoders, keeps the truth."""

import numpy as np
import pytest

from robot import Arm, ConfigurationError, JointTrajectory, SimulatedArm, TrajectoryError


def test_is_an_arm(cyton):
    assert isinstance(SimulatedArm(cyton), Arm)


def test_move_respects_velocity_limits_and_arrives(cyton):
    arm = SimulatedArm(cyton, dt_s=0.005)
    goal = np.array([1.0, -0.5, 0.3, 1.2, -0.8, 0.6, 2.0])
    arm.move_to(goal, speed_scale=0.5)
    np.testing.assert_allclose(arm.read_q(), goal, atol=1e-12)
    t, q = arm.history()
    v = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(v <= 0.5 * cyton.velocity_limits * (1 + 1e-9))
    # the slowest joint sets the duration: 2.0 rad of wrist_roll at half of 5.76 rad/s
    assert arm.time_s == pytest.approx(2.0 / (0.5 * cyton.velocity_limits[6]), abs=arm.dt_s)


def test_encoder_offsets_and_noise_separate_reading_from_truth(cyton):
    offset = np.linspace(-0.01, 0.01, 7)
    arm = SimulatedArm(cyton, encoder_noise_rad=0.002, joint_offset_rad=offset, seed=7)
    goal = np.full(7, 0.3)
    arm.move_to(goal)
    np.testing.assert_allclose(arm.true_q, goal - offset, atol=1e-12)  # settles where the encoders read goal
    readings = np.array([arm.read_q() for _ in range(4000)])
    np.testing.assert_allclose(readings.mean(axis=0), goal, atol=4 * 0.002 / np.sqrt(4000))
    np.testing.assert_allclose(readings.std(axis=0), 0.002, rtol=0.05)


def test_same_seed_same_readings(cyton):
    a = SimulatedArm(cyton, encoder_noise_rad=0.01, seed=3)
    b = SimulatedArm(cyton, encoder_noise_rad=0.01, seed=3)
    np.testing.assert_array_equal(a.read_q(), b.read_q())


def test_execute_follows_a_trajectory(cyton):
    arm = SimulatedArm(cyton, dt_s=0.01)
    t = np.linspace(0, 1.0, 11)
    q = np.outer(np.sin(np.pi * t / 2), np.full(7, 0.5))
    arm.execute(JointTrajectory(t, q))
    ts, qs = arm.history()
    np.testing.assert_allclose(qs[-1], q[-1], atol=1e-12)
    np.testing.assert_allclose(qs, JointTrajectory(t, q).sample(ts), atol=1e-12)


def test_bad_trajectories_and_goals_are_refused_without_moving(cyton):
    arm = SimulatedArm(cyton)
    before = arm.true_q.copy()
    fast = JointTrajectory(np.array([0.0, 0.01]), np.array([np.zeros(7), np.full(7, 0.5)]))
    with pytest.raises(TrajectoryError, match="velocity limit of shoulder_pitch"):
        arm.execute(fast)
    far = JointTrajectory(np.array([0.0, 1.0]), np.array([np.full(7, 0.3), np.full(7, 0.3)]))
    with pytest.raises(TrajectoryError, match="starts"):
        arm.execute(far)
    with pytest.raises(ConfigurationError, match=r"shoulder_pitch at 2.0000 rad, outside \[-1.8326, 1.8326\]"):
        arm.move_to(np.array([0, 2.0, 0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(arm.true_q, before)


def test_gripper(cyton):
    arm = SimulatedArm(cyton)
    assert arm.gripper_width() == pytest.approx(0.03)
    arm.gripper_close()
    assert arm.gripper_width() == 0.0
    arm.gripper_open()
    assert arm.gripper_width() == pytest.approx(0.03)


def test_trajectory_validation():
    with pytest.raises(TrajectoryError, match="start at 0"):
        JointTrajectory(np.array([0.0, 0.0]), np.zeros((2, 3)))
    with pytest.raises(TrajectoryError, match="shape"):
        JointTrajectory(np.array([0.0, 1.0]), np.zeros((3, 3)))
    traj = JointTrajectory(np.array([0.0, 2.0]), np.array([[0.0], [1.0]]))
    assert traj.sample(1.0) == pytest.approx([0.5])
    assert traj.max_velocity() == pytest.approx([0.5])


def test_a_trajectory_leaves_the_callers_arrays_writable():
    t, q = np.array([0.0, 1.0]), np.zeros((2, 7))
    path = JointTrajectory(t, q)
    q[0, 0] = 1.0  # the caller's array, not the trajectory's
    assert path.q[0, 0] == 0.0 and not path.q.flags.writeable


def test_a_trajectory_leaving_the_limits_is_refused_with_its_point_named(cyton):
    arm = SimulatedArm(cyton)
    q = np.zeros((3, 7))
    q[2, 3] = cyton.upper[3] + 0.01
    with pytest.raises(ConfigurationError, match=r"trajectory point 2 puts elbow_pitch"):
        arm.execute(JointTrajectory(np.array([0.0, 1.0, 2.0]), q))
    np.testing.assert_array_equal(arm.true_q, np.zeros(7))  # refused before it moved
