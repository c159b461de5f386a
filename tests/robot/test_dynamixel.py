"""DynamixelArm end to end: the real dynamixel-sdk over the Protocol 1.0 bus emulator on a pty."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

from robot import ConfigurationError, DriverError, JointTrajectory, TrajectoryError
from robot.arm import Arm
from robot.dynamixel import (
    RAD_PER_TICK,
    SPEED_UNIT_RAD_S,
    CommunicationError,
    DynamixelArm,
    DynamixelConfig,
    LatencyTimerWarning,
    ModelMismatchError,
    PortOpenError,
    ServoNotFoundError,
    ServoStatusError,
    TrackingError,
    decode_status_error,
    tune_latency_timer,
)
from robot.dynamixel_emulator import EmulatedBus

ONE_TICK_RAD = RAD_PER_TICK  # 0.00153 rad
# [TZ]'s zero ticks of a real arm (facts/cyton.md), with two joints mounted the other way round.
ZERO_TICKS = (2048, 2048, 2066, 2108, 2078, 2048, 2048)
SIGNS = (1, -1, 1, 1, -1, 1, 1)


@pytest.fixture(scope="module")
def shipped() -> DynamixelConfig:
    return DynamixelConfig.from_yaml()


@pytest.fixture(scope="module")
def calibrated(shipped: DynamixelConfig) -> DynamixelConfig:
    """The shipped config with a real arm's offsets and mixed signs (validated again)."""
    data = shipped.model_dump()
    for joint, zero, sign in zip(data["joints"], ZERO_TICKS, SIGNS, strict=True):
        joint.update(zero_tick=zero, sign=sign)
    data["gripper"]["speed_rad_s"] = 4.0  # quicker tests
    # The test machine is shared: allow for a host that answers late (as a slow USB hub would).
    data.update(min_packet_timeout_ms=150.0, retries=2)
    return DynamixelConfig.model_validate(data)


@pytest.fixture
def bus(calibrated: DynamixelConfig):
    with EmulatedBus.matching(calibrated) as b:  # the arm powered up at q = 0
        yield b


@pytest.fixture
def arm(bus: EmulatedBus, calibrated: DynamixelConfig):
    with DynamixelArm(bus.port_name, calibrated) as a:
        yield a


def open_fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


# ------------------------------------------------------------------------------ config


def test_shipped_config_matches_the_robot_model(shipped: DynamixelConfig, cyton):
    assert shipped.joint_names == cyton.joint_names
    np.testing.assert_allclose([j.lower_rad for j in shipped.joints], cyton.lower, atol=1e-6)
    np.testing.assert_allclose([j.upper_rad for j in shipped.joints], cyton.upper, atol=1e-6)
    # The driver must accept every trajectory the planner may make at the model's limits.
    v = np.array([j.velocity_limit_rad_s for j in shipped.joints])
    assert np.all(v >= cyton.velocity_limits * (1 - 1e-6))
    assert shipped.baudrate == 1_000_000 and shipped.protocol_version == 1.0
    assert [j.id for j in shipped.joints] == list(range(7)) and shipped.gripper.id == 7
    assert shipped.gripper.open_width_m == pytest.approx(cyton.max_gripper_opening_m)


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        ("  - {name: extra, id: 3, zero_tick: 2048, sign: 1, models: [29], velocity_limit_rad_s: 1,"
         " lower_rad: -1, upper_rad: 1}", "unique"),
        ("baudrate: 1000001", "baudrate"),
        ("  - {name: extra, id: 9, zero_tick: 100, sign: 1, models: [29], velocity_limit_rad_s: 1,"
         " lower_rad: -1, upper_rad: 1}", "valid ticks"),
        ("  - {name: extra, id: 9, zero_tick: 2048, sign: 2, models: [29], velocity_limit_rad_s: 1,"
         " lower_rad: -1, upper_rad: 1}", "sign"),
    ],
)  # fmt: skip
def test_bad_config_rejected_with_the_reason(tmp_path: Path, edit: str, words: str):
    text = (Path(__file__).parents[2] / "robot" / "config" / "cyton_dynamixel.yaml").read_text()
    if edit.startswith("baudrate"):
        text = text.replace("baudrate: 1000000", edit)
    else:
        text = text.replace("gripper:", edit + "\ngripper:")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigurationError, match=words):
        DynamixelConfig.from_yaml(path)


def test_status_error_bits_decoded():
    assert decode_status_error(0) == ()
    assert decode_status_error(0x24) == ("overheating", "overload")
    words = ("input voltage", "angle limit", "overheating", "range", "checksum", "overload")
    assert decode_status_error(0x7F) == (*words, "instruction")


# ------------------------------------------------------------------------------ connection


def test_connect_pings_all_checks_models_and_holds_position(bus, calibrated):
    bus.set_position(3, 2300, goal_follows=False)  # moved by hand: the goal register is stale
    arm = DynamixelArm(bus.port_name, calibrated)
    assert isinstance(arm, Arm)
    assert arm.joint_names == calibrated.joint_names
    assert arm.model_numbers == calibrated.servo_models()
    for sid in bus.servo_ids:
        assert bus.register(sid, 24) == 1  # torque on
        assert bus.goal_ticks(sid) == bus.present_ticks(sid)  # nothing jumps when it comes on
    assert bus.present_ticks(3) == 2300
    expected = np.zeros(7)
    expected[3] = (2300 - ZERO_TICKS[3]) * RAD_PER_TICK
    np.testing.assert_allclose(arm.read_q(), expected, atol=1e-12)
    arm.close()


def test_ticks_radians_round_trip_with_offsets_and_signs(bus, arm, calibrated):
    rng = np.random.default_rng(0)
    ticks = rng.integers(0, 4096, size=(100, 7))
    np.testing.assert_array_equal(arm.q_to_ticks(arm.ticks_to_q(ticks)), ticks)
    zero, sign = np.array(ZERO_TICKS), np.array(SIGNS)
    # A goal lands on the tick the offset and sign table says, and reads back within half a tick.
    q = np.array([0.4, -0.3, 0.2, -0.5, 0.25, -0.1, 0.6])
    arm.move_to(q, speed_scale=1.0)
    expected = np.rint(zero + sign * q / RAD_PER_TICK).astype(int)
    present = [bus.present_ticks(j.id) for j in calibrated.joints]
    np.testing.assert_array_equal(present, expected)
    np.testing.assert_allclose(arm.read_q(), q, atol=ONE_TICK_RAD / 2 + 1e-12)
    # Reading: a servo set by hand to tick t reads sign * (t - zero) * 2 pi / 4096.
    bus.set_position(3, 2300)
    assert arm.read_q()[3] == pytest.approx((2300 - 2108) * 2 * np.pi / 4096, abs=1e-12)
    bus.set_position(1, 2300)
    assert arm.read_q()[1] == pytest.approx(-(2300 - 2048) * 2 * np.pi / 4096, abs=1e-12)


def test_joint_order_from_the_model(bus, calibrated):
    names = tuple(reversed(calibrated.joint_names))
    with DynamixelArm(bus.port_name, calibrated, joint_names=names) as arm:
        assert arm.joint_names == names
        bus.set_position(6, 2048 + 100)  # wrist_roll, now first
        assert arm.read_q()[0] == pytest.approx(100 * RAD_PER_TICK, abs=1e-12)
    with pytest.raises(ConfigurationError, match="do not match"):
        DynamixelArm(bus.port_name, calibrated, joint_names=names[:-1])


# ------------------------------------------------------------------------------ motion


@pytest.mark.parametrize("bulk_read", [True, False], ids=["bulk_read", "sequential_reads"])
def test_trajectory_executed_and_read_back(bus, calibrated, bulk_read):
    config = calibrated.model_copy(update={"bulk_read": bulk_read})
    with DynamixelArm(bus.port_name, config) as arm:
        q0 = arm.read_q()
        q1 = np.array([0.5, -0.4, 0.3, 0.45, -0.35, 0.4, -0.6])
        t = np.linspace(0.0, 0.5, 6)
        traj = JointTrajectory(t, q0 + np.outer(t / t[-1], q1 - q0))
        arm.execute(traj)
        np.testing.assert_allclose(arm.read_q(), q1, atol=ONE_TICK_RAD)
        log = arm.last_execution
        # What was streamed: the trajectory sampled at 50 Hz, one sample a cycle.
        t_cmd = np.arange(1, 26) * 0.02
        np.testing.assert_allclose(log.q_commanded, traj.sample(t_cmd), atol=ONE_TICK_RAD / 2)
        # The final goal is resent at a settling speed (20% of the limits), so that a servo lagging
        # at the end of a trajectory that stops does not crawl at its last step's near-zero speed.
        units = np.ceil(arm.velocity_limits * 0.2 / SPEED_UNIT_RAD_S - 1e-9)
        speed_regs = [bus.register(j.id, 32, 2) for j in config.joints]
        np.testing.assert_array_equal(speed_regs, units)
        # What was read (timing-independent properties: no wall-clock tolerances here): every
        # joint moved steadily toward the goal, never stepping back, never ahead of the last
        # goal sent, and was on its way mid-trajectory.
        progress = (log.q_measured - q0) * np.sign(q1 - q0)
        commanded = (log.q_commanded - q0) * np.sign(q1 - q0)
        assert np.all(np.diff(progress, axis=0) >= -1e-12)
        assert np.all(progress[1:] <= commanded[:-1] + 1e-12)
        assert np.all(progress[12] > 0.0) and np.all(progress[12] < np.abs(q1 - q0))


def test_single_sample_trajectory_holds_the_arm(arm):
    q = arm.read_q() + 0.01
    arm.execute(JointTrajectory(np.array([0.0]), q[None, :]))
    np.testing.assert_allclose(arm.read_q(), q, atol=ONE_TICK_RAD)


def test_blocked_joint_stops_the_trajectory(bus, arm):
    q0 = arm.read_q()
    q1 = q0.copy()
    q1[2] += 1.0
    bus.set_blocked(2)
    t = np.array([0.0, 0.5])
    with pytest.raises(TrackingError, match="shoulder_yaw lags its command"):
        arm.execute(JointTrajectory(t, np.vstack([q0, q1])))
    # The arm was told to stay where it is, not to push on (a read orders us after that write).
    arm.read_q()
    assert bus.goal_ticks(2) == bus.present_ticks(2)


def test_gripper_open_close_width(arm, calibrated):
    arm.gripper_close()
    assert arm.gripper_width() == pytest.approx(0.0, abs=1e-4)
    arm.gripper_open()
    assert arm.gripper_width() == pytest.approx(calibrated.gripper.open_width_m, abs=1e-4)
    assert arm.gripper_move(0.01) == pytest.approx(0.01, abs=1e-4)
    with pytest.raises(ConfigurationError, match="gripper width"):
        arm.gripper_move(0.05)


def test_gripper_closing_on_an_object_stops_at_its_width(bus, arm, calibrated):
    g = calibrated.gripper
    arm.gripper_open()
    bus.set_position(g.id, g.ticks(0.012))  # fingers now on a 12 mm object
    bus.set_blocked(g.id)
    arm.gripper_close()
    assert arm.gripper_width() == pytest.approx(0.012, abs=1e-4)


def test_goals_outside_limits_rejected_and_not_sent(bus, arm):
    goals_before = [bus.goal_ticks(i) for i in range(7)]
    q = np.zeros(7)
    q[1] = 2.0  # shoulder_pitch limit is 1.8326
    with pytest.raises(ConfigurationError, match=r"shoulder_pitch = 2\.0000 not in"):
        arm.move_to(q)
    with pytest.raises(ConfigurationError, match="shape"):
        arm.move_to(np.zeros(6))
    with pytest.raises(ConfigurationError, match="speed_scale"):
        arm.move_to(np.zeros(7), speed_scale=1.5)
    t = np.array([0.0, 2.0])
    with pytest.raises(ConfigurationError, match="shoulder_pitch"):
        arm.execute(JointTrajectory(t, np.vstack([np.zeros(7), q])))
    fast = np.zeros(7)
    fast[0] = 2.0  # 20 rad/s
    with pytest.raises(TrajectoryError, match="velocity limits: shoulder_roll"):
        arm.execute(JointTrajectory(np.array([0.0, 0.1]), np.vstack([np.zeros(7), fast])))
    with pytest.raises(TrajectoryError, match="move_to"):
        arm.execute(JointTrajectory(np.array([0.0, 2.0]), np.vstack([fast, fast])))
    assert [bus.goal_ticks(i) for i in range(7)] == goals_before


# ------------------------------------------------------------------------------ faults


def test_missing_servos_reported_by_id(calibrated):
    models = calibrated.servo_models()
    del models[3], models[5]
    fds = open_fds()
    with EmulatedBus(models) as bus:
        with pytest.raises(ServoNotFoundError) as info:
            DynamixelArm(bus.port_name, calibrated)
        assert info.value.missing == (3, 5)
        assert info.value.answered == (0, 1, 2, 4, 6, 7)
        assert "servos [3, 5] did not answer" in str(info.value)
        assert "answered: [0, 1, 2, 4, 6, 7]" in str(info.value)
        assert bus.port_name in str(info.value)
    assert open_fds() == fds  # the failed connect closed its port


def test_wrong_model_number_reported(calibrated):
    models = calibrated.servo_models()
    models[1] = 29  # an MX-28 where the config expects an MX-106
    with EmulatedBus(models) as bus, pytest.raises(ModelMismatchError) as info:
        DynamixelArm(bus.port_name, calibrated)
    assert "shoulder_pitch (id 1): found model 29, expected 320" in str(info.value)
    assert info.value.mismatches == (("shoulder_pitch", 1, 29, (320,)),)


def test_status_error_reported_in_words(bus, arm):
    bus.set_error(4, 0x20 | 0x04)
    with pytest.raises(ServoStatusError, match="servo 4 reports overheating, overload error") as info:
        arm.read_q()
    assert info.value.servo_id == 4 and info.value.bits == 0x24
    bus.set_error(4, 0)
    arm.read_q()


def test_tolerated_status_error_only_warns(bus, calibrated):
    config = calibrated.model_copy(update={"tolerated_errors": ("input voltage",)})
    bus.set_error(2, 0x01)
    with pytest.warns(RuntimeWarning, match="servo 2 reports input voltage"):
        arm = DynamixelArm(bus.port_name, config)
    with arm:
        arm.read_q()  # works, and warns no more
        bus.set_error(2, 0x01 | 0x20)
        with pytest.raises(ServoStatusError, match="servo 2 reports input voltage, overload"):
            arm.read_q()
    assert all(bus.register(sid, 24) == 0 for sid in bus.servo_ids)  # released despite the alarm
    with pytest.raises(ValueError, match="unknown status errors"):
        DynamixelConfig.model_validate({**calibrated.model_dump(), "tolerated_errors": ["brownout"]})


def test_missing_port_says_which_and_what_to_check(calibrated):
    with pytest.raises(PortOpenError, match=r"'/dev/ttyUSB_absent'.*adapter"):
        DynamixelArm("/dev/ttyUSB_absent", calibrated)
    with pytest.raises(DriverError, match="cannot open"):
        DynamixelArm("/dev/null", calibrated)  # exists, but is no serial port


def test_port_held_by_another_driver_is_refused(arm, bus, calibrated):
    with pytest.raises(PortOpenError, match="another program holds the port"):
        DynamixelArm(bus.port_name, calibrated)
    arm.read_q()  # the first driver is undisturbed


def test_unplugged_adapter_reported_and_close_still_releases_the_port(calibrated):
    fds = open_fds()
    bus = EmulatedBus.matching(calibrated).start()
    arm = DynamixelArm(bus.port_name, calibrated)
    bus.stop()  # the bus vanishes under the driver, as when the USB adapter is pulled
    with pytest.raises(CommunicationError, match="unplugged"):
        arm.read_q()
    with pytest.warns(RuntimeWarning, match="could not release torque"):
        arm.close()
    assert open_fds() == fds


def test_close_torques_off_is_idempotent_and_leaks_nothing(calibrated):
    fds, threads = open_fds(), threading.active_count()
    with EmulatedBus(calibrated.servo_models()) as bus:
        arm = DynamixelArm(bus.port_name, calibrated)
        arm.close()
        assert all(bus.register(sid, 24) == 0 for sid in bus.servo_ids)
        arm.close()
        with pytest.raises(DriverError, match="closed"):
            arm.read_q()
        with DynamixelArm(bus.port_name, calibrated) as again:  # the port can be reopened
            again.read_q()
    assert not bus.running
    assert open_fds() == fds and threading.active_count() == threads


# ------------------------------------------------------------------------------ latency timer


def test_latency_timer_lowered_when_writable(tmp_path: Path):
    timer = tmp_path / "ttyUSB0" / "latency_timer"
    timer.parent.mkdir()
    timer.write_text("16\n")
    assert tune_latency_timer("/dev/ttyUSB0", 1, sysfs_root=tmp_path) == 1
    assert timer.read_text().strip() == "1"
    assert tune_latency_timer("/dev/pts/3", 1, sysfs_root=tmp_path) is None  # not a USB adapter


def test_latency_timer_warns_never_fails(tmp_path: Path, monkeypatch):
    with pytest.warns(LatencyTimerWarning, match="cannot read"):
        assert tune_latency_timer("/dev/ttyUSB1", 1, sysfs_root=tmp_path) is None
    timer = tmp_path / "ttyUSB0" / "latency_timer"
    timer.parent.mkdir()
    timer.write_text("16\n")

    def refuse(*args, **kwargs):
        raise PermissionError("read-only")

    monkeypatch.setattr(Path, "write_text", refuse)
    with pytest.warns(LatencyTimerWarning, match="16 ms and cannot be lowered"):
        assert tune_latency_timer("/dev/ttyUSB0", 1, sysfs_root=tmp_path) == 16


# ------------------------------------------------------------------------------ the emulator itself


def test_emulator_speaks_protocol_1_like_a_real_bus(monkeypatch):
    from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler, port_handler

    # The SDK waits 2 x 16 ms + 2 ms for a status; give a loaded test machine more room.
    monkeypatch.setattr(port_handler, "LATENCY_TIMER", 100)

    with EmulatedBus({1: 29, 2: 310, 4: 320}) as bus:
        port, ph = PortHandler(bus.port_name), PacketHandler(1.0)
        assert port.setBaudRate(1_000_000)
        try:
            assert ph.ping(port, 2) == (310, COMM_SUCCESS, 0)
            assert ph.ping(port, 3)[1] == COMM_RX_TIMEOUT
            # Bulk read: servos answer in the order asked; the absent id 3 silences id 4 after it.
            param = [2, 4, 36, 2, 1, 36, 2, 3, 36, 2, 2, 36]
            assert ph.bulkReadTx(port, param, len(param)) == COMM_SUCCESS
            answers = [ph.rxPacket(port) for _ in range(3)]
            assert [(rx[2], result) for rx, result in answers[:2]] == [(4, 0), (1, 0)]
            assert answers[2][1] != COMM_SUCCESS
            # Writes to read-only addresses, and goals out of range, set the range error bit.
            assert ph.write2ByteTxRx(port, 1, 36, 100) == (COMM_SUCCESS, 0x08)
            assert ph.write2ByteTxRx(port, 1, 30, 5000) == (COMM_SUCCESS, 0x08)
            # A packet with a wrong checksum gets a status with the checksum bit.
            port.writePort(bytes([0xFF, 0xFF, 1, 2, 1, 0x00]))
            port.setPacketTimeoutMillis(50)
            rx, result = ph.rxPacket(port)
            assert result == COMM_SUCCESS and rx[4] == 0x10
        finally:
            port.closePort()
