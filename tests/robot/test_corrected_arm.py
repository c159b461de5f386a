"""OffsetCorrectedArm: the layers above it see true joint angles through a calibrated offset table."""

import numpy as np
import pytest

from robot import Arm, ConfigurationError, JointTrajectory, OffsetCorrectedArm, SimulatedArm

OFFSET = np.radians([0.1, -0.2, 0.05, 0.3, -0.1, 0.15, 0.0])


def test_commands_and_readings_are_true_angles_when_the_offsets_are_right(cyton):
    raw = SimulatedArm(cyton, joint_offset_rad=OFFSET)
    arm = OffsetCorrectedArm(raw, OFFSET)
    assert isinstance(arm, Arm)
    goal = np.array([0.4, -0.3, 0.2, 1.0, -0.5, 0.3, 1.0])
    arm.move_to(goal)
    np.testing.assert_allclose(raw.true_q, goal, atol=1e-12)  # the joints stand at the model's angles
    np.testing.assert_allclose(arm.read_q(), goal, atol=1e-12)
    path = JointTrajectory(np.array([0.0, 1.0, 2.0]), np.array([goal, goal + 0.1, goal - 0.2]))
    arm.execute(path)
    np.testing.assert_allclose(raw.true_q, goal - 0.2, atol=1e-12)


def test_uncorrected_the_same_command_misses_by_the_offsets(cyton):
    raw = SimulatedArm(cyton, joint_offset_rad=OFFSET)
    raw.move_to(np.zeros(7))
    np.testing.assert_allclose(raw.true_q, -OFFSET, atol=1e-12)


@pytest.mark.parametrize("bad", [np.zeros(6), np.r_[np.zeros(6), np.nan]])
def test_offsets_of_the_wrong_size_or_not_finite_are_refused(cyton, bad):
    with pytest.raises(ConfigurationError, match="7 finite values"):
        OffsetCorrectedArm(SimulatedArm(cyton), bad)


def test_narrowed_limits_keep_true_angles_and_commands_inside(cyton):
    from robot import limits_within_offsets

    narrow = limits_within_offsets(cyton, OFFSET)
    arm = OffsetCorrectedArm(SimulatedArm(cyton, joint_offset_rad=OFFSET), OFFSET)
    for q in (narrow.lower, narrow.upper):  # planning on the narrowed model, the corners are valid
        assert cyton.within_limits(q) and cyton.within_limits(q + OFFSET)
        arm.move_to(q)
    assert np.all(narrow.upper - narrow.lower >= cyton.upper - cyton.lower - np.abs(OFFSET) - 1e-12)
    assert narrow.within_limits(narrow.random_q(np.random.default_rng(0)))
