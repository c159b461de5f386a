"""load_robot: the project's Cyton and the robots of example-robot-data, found offline."""

import re
from pathlib import Path

import numpy as np
import pytest

from robot import ConfigurationError, RobotDescriptionError, UnknownRobotError, load_robot, robot_names

ASKED_FOR = ["panda", "ur5", "ur3", "ur10", "kinova", "xarm7", "z1", "so100", "double_pendulum", "talos_left_arm"]


@pytest.mark.parametrize("name", ASKED_FOR)
def test_example_robot_data_robots_load_and_move(name):
    robot = load_robot(name)
    assert robot.nq >= 1 and len(robot.joint_names) == robot.nq
    q = robot.random_q(np.random.default_rng(0))
    T = robot.fk(q, robot.frame_names[-1])
    assert T.shape == (4, 4) and np.allclose(T[3], (0, 0, 0, 1))
    np.testing.assert_allclose(robot.fk_batch(q[None], robot.frame_names[-1])[0], T, atol=1e-12)


def _missing_files(urdf: str) -> list[str]:
    """Absolute ``file://`` meshes a URDF names that are not on this machine."""
    text = Path(urdf).read_text()
    return [f for f in re.findall(r'filename="file://(/[^"]+)"', text) if not Path(f).exists()]


@pytest.mark.slow
def test_every_example_robot_data_robot_loads():
    failed = {}
    for name in robot_names():
        try:
            load_robot(name)
        except RobotDescriptionError as e:  # collect them all, then report
            failed[name] = str(e)
    # The only excuse: a URDF that points at meshes outside example-robot-data (romeo_laas_small
    # names a NAOqi SDK under /usr/Romeo); the error must say which file it is about.
    from robot.loader import _erd_catalogue

    for name, message in list(failed.items()):
        urdf = str(_erd_catalogue()[name])
        if _missing_files(urdf) and urdf in message:
            del failed[name]
    assert not failed, failed


def test_panda_fingers_are_held_open_not_in_q():
    panda = load_robot("panda")
    assert panda.nq == 7 and panda.gripper_opening_m == pytest.approx(0.08)
    assert "panda_finger_joint1" not in panda.joint_names


def test_unknown_robot_lists_the_names_that_exist():
    with pytest.raises(UnknownRobotError) as e:
        load_robot("cyton_alpha")
    assert "cyton" in e.value.known and "panda" in e.value.known and "ur5" in e.value.known
    assert "known robots:" in str(e.value)


def test_gripper_opening_outside_the_stroke_is_rejected():
    with pytest.raises(ConfigurationError, match=r"\[0, 0.03\]"):
        load_robot("cyton", gripper_opening_m=0.05)
    closed = load_robot("cyton", gripper_opening_m=0.0)
    assert closed.gripper_opening_m == 0.0
