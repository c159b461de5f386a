"""The real Cyton arm over a Dynamixel Protocol 1.0 bus, through PyPI ``dynamixel-sdk``.

:class:`DynamixelArm` implements :class:`robot.arm.Arm`: joint positions in radians
in the config's joint order, converted to servo ticks through a per-joint zero tick
and sign (4096 ticks a revolution). Goals and speeds go out in one SYNC_WRITE a
cycle; present positions come back in one BULK_READ (``GroupBulkRead`` is broken
under Protocol 1.0 in dynamixel-sdk 4.1.0, so the packet handler's ``bulkReadTx``
and ``rxPacket`` are called directly). Every status packet's error byte is checked
and decoded. The driver never knows whether the bus is real or
:class:`robot.dynamixel_emulator.EmulatedBus`.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import importlib.resources
import math
import os
import termios
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from robot.errors import ConfigurationError, DriverError, TrajectoryError
from robot.trajectory import JointTrajectory

__all__ = [
    "CommunicationError",
    "DynamixelArm",
    "DynamixelConfig",
    "ExecutionLog",
    "GripperServoConfig",
    "JointServoConfig",
    "LatencyTimerWarning",
    "ModelMismatchError",
    "MotionTimeoutError",
    "PortOpenError",
    "ServoNotFoundError",
    "ServoStatusError",
    "TrackingError",
    "decode_status_error",
    "tune_latency_timer",
]

TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
# Moving Speed unit of the MX series in joint mode: 0.114 rpm.
SPEED_UNIT_RAD_S = 0.114 * 2.0 * math.pi / 60.0
_MAX_SPEED_UNITS = 1023

# Protocol 1.0 control table of the MX series.
ADDR_MODEL_NUMBER = 0
ADDR_TORQUE_ENABLE = 24
ADDR_GOAL_POSITION = 30  # 2 bytes, followed by Moving Speed (32, 2 bytes)
ADDR_MOVING_SPEED = 32
ADDR_TORQUE_LIMIT = 34
ADDR_PRESENT_POSITION = 36
ADDR_MOVING = 46
_STATE_LENGTH = ADDR_MOVING - ADDR_PRESENT_POSITION + 1  # present position .. moving

# Protocol 1.0 status error bits, low to high.
STATUS_ERROR_BITS = (
    "input voltage",
    "angle limit",
    "overheating",
    "range",
    "checksum",
    "overload",
    "instruction",
)

_SUPPORTED_BAUDRATES = frozenset(
    {9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000,
     1152000, 2000000, 2500000, 3000000, 3500000, 4000000}
)  # fmt: skip
_RETRYABLE = frozenset({COMM_RX_TIMEOUT, COMM_RX_CORRUPT})
_LIMIT_TOL_RAD = 1e-6  # as SimulatedArm: goals computed at a limit may overshoot it by rounding
_USB_SERIAL_SYSFS = Path("/sys/bus/usb-serial/devices")
DEFAULT_CONFIG = "cyton_dynamixel.yaml"


# ---------------------------------------------------------------------------------------- errors


class PortOpenError(DriverError):
    """The serial port does not exist or cannot be opened."""

    def __init__(self, port: str, reason: str):
        self.port = port
        self.reason = reason
        super().__init__(f"cannot open Dynamixel port {port!r}: {reason}")


class ServoNotFoundError(DriverError):
    """Servos that the config lists did not answer a ping."""

    def __init__(self, port: str, missing: Sequence[int], answered: Sequence[int]):
        self.port = port
        self.missing = tuple(sorted(missing))
        self.answered = tuple(sorted(answered))
        super().__init__(
            f"servos {list(self.missing)} did not answer on {port!r} "
            f"(answered: {list(self.answered) or 'none'}); check the bus cable, the servos' power, "
            f"their IDs and the baud rate"
        )


class ModelMismatchError(DriverError):
    """A servo's model number is not one the config accepts for its joint."""

    def __init__(self, mismatches: Sequence[tuple[str, int, int, tuple[int, ...]]]):
        self.mismatches = tuple(mismatches)
        parts = [
            f"{name} (id {sid}): found model {found}, expected {' or '.join(map(str, expected))}"
            for name, sid, found, expected in self.mismatches
        ]
        super().__init__(
            "servo model numbers do not match the config: "
            + "; ".join(parts)
            + " (MX-28 = 29, MX-64 = 310, MX-106 = 320; fix the wiring or the config's `models`)"
        )


class ServoStatusError(DriverError):
    """A servo reported error bits in its status packet."""

    def __init__(self, servo_id: int, bits: int, context: str):
        self.servo_id = servo_id
        self.bits = bits
        self.words = decode_status_error(bits)
        super().__init__(f"servo {servo_id} reports {', '.join(self.words)} error (status 0x{bits:02x}) {context}")


class CommunicationError(DriverError):
    """A transaction failed: no status packet, a corrupt one, or a port fault."""


class MotionTimeoutError(DriverError):
    """The servos did not reach their goal in time."""


class TrackingError(DriverError):
    """During a trajectory the measured joints fell too far behind the commanded ones."""


class LatencyTimerWarning(RuntimeWarning):
    """The USB serial adapter's latency timer could not be read or lowered."""


def decode_status_error(bits: int) -> tuple[str, ...]:
    """Words for the set bits of a Protocol 1.0 status error byte, low bit first."""
    return tuple(word for k, word in enumerate(STATUS_ERROR_BITS) if bits & (1 << k))


# ---------------------------------------------------------------------------------------- config


class JointServoConfig(BaseModel):
    """One arm joint's servo.

    ``q = sign * (tick - zero_tick) * 2 pi / 4096``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    id: int = Field(ge=0, le=252, description="servo id on the bus")
    zero_tick: int = Field(ge=0, lt=TICKS_PER_REV, description="tick at q = 0 rad")
    sign: Literal[-1, 1] = Field(description="+1 when ticks increase with q")
    models: tuple[int, ...] = Field(min_length=1, description="accepted model numbers")
    velocity_limit_rad_s: float = Field(gt=0.0)
    lower_rad: float
    upper_rad: float

    @model_validator(mode="after")
    def _limits(self) -> JointServoConfig:
        if not self.lower_rad < self.upper_rad:
            raise ValueError(f"joint {self.name}: lower_rad {self.lower_rad} must be < upper_rad {self.upper_rad}")
        if self.velocity_limit_rad_s > _MAX_SPEED_UNITS * SPEED_UNIT_RAD_S:
            raise ValueError(
                f"joint {self.name}: velocity_limit_rad_s {self.velocity_limit_rad_s} exceeds what "
                f"Moving Speed can command ({_MAX_SPEED_UNITS * SPEED_UNIT_RAD_S:.2f} rad/s)"
            )
        ticks = [self.zero_tick + self.sign * q / RAD_PER_TICK for q in (self.lower_rad, self.upper_rad)]
        if min(ticks) < 0 or max(ticks) > TICKS_PER_REV - 1:
            raise ValueError(
                f"joint {self.name}: limits [{self.lower_rad}, {self.upper_rad}] rad map to ticks "
                f"[{min(ticks):.0f}, {max(ticks):.0f}] with zero_tick {self.zero_tick}; "
                "valid ticks are 0-4095"
            )
        return self


class GripperServoConfig(BaseModel):
    """The gripper's servo and its linear tick <-> opening map."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: int = Field(ge=0, le=252)
    models: tuple[int, ...] = Field(min_length=1)
    closed_tick: int = Field(ge=0, lt=TICKS_PER_REV, description="tick with the fingers touching")
    open_tick: int = Field(ge=0, lt=TICKS_PER_REV, description="tick fully open")
    open_width_m: float = Field(gt=0.0, description="opening between the fingers at open_tick")
    speed_rad_s: float = Field(gt=0.0, le=_MAX_SPEED_UNITS * SPEED_UNIT_RAD_S)
    torque_limit_fraction: float = Field(
        0.5,
        gt=0.0,
        le=1.0,
        description="share of the servo's torque when gripping (protects it on a stall)",
    )

    @model_validator(mode="after")
    def _stroke(self) -> GripperServoConfig:
        if self.closed_tick == self.open_tick:
            raise ValueError("gripper closed_tick and open_tick must differ")
        return self

    def ticks(self, width_m: float) -> int:
        return round(self.closed_tick + (self.open_tick - self.closed_tick) * width_m / self.open_width_m)

    def width_m(self, tick: int) -> float:
        return (tick - self.closed_tick) / (self.open_tick - self.closed_tick) * self.open_width_m


class DynamixelConfig(BaseModel):
    """Everything :class:`DynamixelArm` needs to know about the bus and the arm's servos."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    baudrate: int = Field(1_000_000, description="bus baud rate (the servos' setting)")
    protocol_version: Literal[1.0] = 1.0
    joints: tuple[JointServoConfig, ...] = Field(min_length=1, description="in the arm's joint order")
    gripper: GripperServoConfig | None = None
    rate_hz: float = Field(50.0, gt=0.0, le=500.0, description="trajectory streaming rate")
    goal_tolerance_ticks: int = Field(2, ge=0, le=50, description="a joint within this of its goal has arrived")
    settle_timeout_s: float = Field(2.0, gt=0.0, description="time allowed past a motion's nominal end")
    start_tolerance_rad: float = Field(
        0.05, gt=0.0, description="largest gap between the arm and a trajectory's first sample"
    )
    max_tracking_error_rad: float = Field(
        0.2, gt=0.0, description="abort a trajectory when a joint lags its command by more (plus one step)"
    )
    velocity_tolerance: float = Field(
        0.01, ge=0.0, le=0.5, description="relative slack on velocity limits for trajectories"
    )
    retries: int = Field(1, ge=0, le=10, description="repeats of a read or confirmed write whose status was lost")
    min_packet_timeout_ms: float = Field(
        0.0, ge=0.0, le=1000.0, description="floor on the wait for a status packet (0: the SDK's)"
    )
    tolerated_errors: tuple[str, ...] = Field(
        (), description='status error bits that only warn, e.g. ("input voltage",) on a weak supply'
    )
    bulk_read: bool = Field(True, description="one BULK_READ a cycle; False reads servos one by one")
    latency_timer_ms: int = Field(1, ge=1, le=255, description="target for a ttyUSB adapter's latency timer")
    torque_off_on_close: bool = Field(
        True, description="release the servos on close (an arm not resting on its stops will sag)"
    )

    @field_validator("baudrate")
    @classmethod
    def _baud(cls, v: int) -> int:
        if v not in _SUPPORTED_BAUDRATES:
            raise ValueError(f"baudrate {v} is not one dynamixel-sdk supports: {sorted(_SUPPORTED_BAUDRATES)}")
        return v

    @field_validator("tolerated_errors")
    @classmethod
    def _error_words(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        unknown = [w for w in v if w not in STATUS_ERROR_BITS]
        if unknown:
            raise ValueError(f"unknown status errors {unknown}; known: {list(STATUS_ERROR_BITS)}")
        return v

    @model_validator(mode="after")
    def _unique(self) -> DynamixelConfig:
        names = [j.name for j in self.joints]
        if len(set(names)) != len(names):
            raise ValueError(f"joint names must be unique, got {names}")
        ids = [j.id for j in self.joints] + ([self.gripper.id] if self.gripper else [])
        if len(set(ids)) != len(ids):
            raise ValueError(f"servo ids must be unique across joints and gripper, got {ids}")
        return self

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike | None = None) -> DynamixelConfig:
        """Load a config file; ``None`` loads the shipped Cyton config.

        Raises:
            ConfigurationError: the file is missing, not YAML, or has bad values.
        """
        try:
            if path is None:
                text = importlib.resources.files("robot").joinpath("config", DEFAULT_CONFIG).read_text()
                where = f"robot/config/{DEFAULT_CONFIG}"
            else:
                text = Path(path).read_text()
                where = str(path)
        except OSError as e:
            raise ConfigurationError(f"cannot read Dynamixel config {path}: {e}") from e
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise ConfigurationError(f"Dynamixel config {where} is not valid YAML: {str(e).splitlines()[0]}") from None
        try:
            return cls.model_validate(data)
        except ValidationError as e:  # one line: each field, what it must be, the value it got
            fields = "; ".join(f"{'.'.join(map(str, x['loc']))}: {x['msg']}, got {x['input']!r}" for x in e.errors())
            raise ConfigurationError(f"Dynamixel config {where} is invalid: {fields}") from None

    def servo_models(self) -> dict[int, int]:
        """Servo id -> the first model number accepted for it: what a matching bus holds."""
        out = {j.id: j.models[0] for j in self.joints}
        if self.gripper is not None:
            out[self.gripper.id] = self.gripper.models[0]
        return out

    def q_to_ticks(self, q: np.ndarray) -> np.ndarray:
        """Joint radians (..., n) in the config's order -> integer servo ticks (..., n)."""
        zero, sign = self._zero_sign()
        return _q_to_ticks(q, zero, sign)

    def ticks_to_q(self, ticks: np.ndarray) -> np.ndarray:
        """Servo ticks (..., n) -> joint radians (..., n) in the config's order."""
        zero, sign = self._zero_sign()
        return _ticks_to_q(ticks, zero, sign)

    def _zero_sign(self) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.array([j.zero_tick for j in self.joints], dtype=float),
            np.array([j.sign for j in self.joints], dtype=float),
        )

    def reordered(self, joint_names: Sequence[str]) -> DynamixelConfig:
        """This config with its joints in ``joint_names`` order (e.g. a robot model's).

        Raises:
            ConfigurationError: the names are not exactly the config's joints.
        """
        by_name = {j.name: j for j in self.joints}
        names = list(joint_names)
        if sorted(names) != sorted(by_name):
            raise ConfigurationError(f"joint names {names} do not match the Dynamixel config's joints {list(by_name)}")
        return self.model_copy(update={"joints": tuple(by_name[n] for n in names)})


# ---------------------------------------------------------------------------------------- helpers


def tune_latency_timer(port: str, target_ms: int = 1, sysfs_root: Path = _USB_SERIAL_SYSFS) -> int | None:
    """Lower a USB serial adapter's latency timer (Linux default 16 ms) to ``target_ms``.

    Only for ``ttyUSB`` ports (symlinks such as ``/dev/serial/by-id/...`` are resolved).
    Warns with :class:`LatencyTimerWarning` when the timer cannot be read or written;
    never raises.

    Returns:
        The latency timer in ms after the call, or None when it does not apply or is unknown.
    """
    tty = Path(os.path.realpath(port)).name
    if not tty.startswith("ttyUSB"):
        return None
    path = sysfs_root / tty / "latency_timer"
    try:
        current = int(path.read_text().strip())
    except (OSError, ValueError) as e:
        warnings.warn(
            f"cannot read the latency timer of {port} at {path}: {e}",
            LatencyTimerWarning,
            stacklevel=2,
        )
        return None
    if current <= target_ms:
        return current
    try:
        path.write_text(f"{target_ms}\n")
    except OSError as e:
        warnings.warn(
            f"the latency timer of {port} is {current} ms and cannot be lowered ({e}): "
            f"each bus read will take about {current} ms; run `echo {target_ms} | sudo tee {path}` "
            "or add a udev rule",
            LatencyTimerWarning,
            stacklevel=2,
        )
        return current
    return target_ms


@dataclass(frozen=True)
class ExecutionLog:
    """What :meth:`DynamixelArm.execute` commanded and measured, one row a cycle.

    Attributes:
        t_s: (K,) time of each cycle since the start of the trajectory.
        q_commanded: (K, n) goal sent in that cycle (radians, quantised to ticks).
        q_measured: (K, n) positions read at the start of that cycle.
    """

    t_s: np.ndarray
    q_commanded: np.ndarray
    q_measured: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.t_s, self.q_commanded, self.q_measured):
            a.setflags(write=False)


def _q_to_ticks(q: np.ndarray, zero: np.ndarray, sign: np.ndarray) -> np.ndarray:
    return np.rint(zero + sign * np.asarray(q, dtype=float) / RAD_PER_TICK).astype(np.int64)


def _ticks_to_q(ticks: np.ndarray, zero: np.ndarray, sign: np.ndarray) -> np.ndarray:
    return sign * (np.asarray(ticks, dtype=float) - zero) * RAD_PER_TICK


def _speed_units(speed_rad_s: np.ndarray) -> np.ndarray:
    """Moving Speed register values, rounded up (a servo is never late), never 0 (= no limit)."""
    units = np.ceil(np.asarray(speed_rad_s) / SPEED_UNIT_RAD_S - 1e-9)
    return np.clip(units, 1, _MAX_SPEED_UNITS).astype(np.int64)


def _goal_map(ids: Sequence[int], ticks: np.ndarray, speeds: np.ndarray) -> dict[int, tuple[int, int]]:
    return {sid: (int(t), int(v)) for sid, t, v in zip(ids, ticks, speeds, strict=True)}


class _TimedPort(PortHandler):
    """The SDK's port with a floor on the status-packet timeout.

    dynamixel-sdk waits 34 ms plus the transfer time for a status packet (it assumes the
    adapter's default 16 ms latency timer); a slow adapter, hub or host may need longer.
    """

    def __init__(self, port_name: str, min_timeout_ms: float):
        super().__init__(port_name)
        self._min_timeout_ms = float(min_timeout_ms)

    def setPacketTimeout(self, packet_length):
        super().setPacketTimeout(packet_length)
        self.packet_timeout = max(self.packet_timeout, self._min_timeout_ms)


# ---------------------------------------------------------------------------------------- driver


class DynamixelArm:
    """The Cyton (or any position-controlled Dynamixel MX arm) on a Protocol 1.0 bus.

    Connecting pings every servo, checks model numbers, holds each servo at its present
    position and enables torque. Use it as a context manager, or call :meth:`close`.

    Args:
        port: serial device of the USB adapter, e.g. ``"/dev/ttyUSB0"``.
        config: servo table and driver settings; default the shipped Cyton config.
        joint_names: joint order to use (e.g. ``load_robot("cyton").joint_names``); default
            the config's order.

    Raises:
        PortOpenError: the port is missing or cannot be opened.
        ServoNotFoundError: servos did not answer a ping (the message lists which did).
        ModelMismatchError: a servo's model number is not the config's.
        ServoStatusError: a servo reports an error (overload, overheating, ...).
        ConfigurationError: ``joint_names`` do not match the config.
    """

    def __init__(
        self,
        port: str,
        config: DynamixelConfig | None = None,
        *,
        joint_names: Sequence[str] | None = None,
    ):
        config = DynamixelConfig.from_yaml() if config is None else config
        if joint_names is not None:
            config = config.reordered(joint_names)
        self.config = config
        self.port_name = str(port)
        self.joint_names: tuple[str, ...] = config.joint_names
        self._ids = [j.id for j in config.joints]
        self._all_ids = self._ids + ([config.gripper.id] if config.gripper else [])
        self._zero, self._sign = config._zero_sign()
        self.lower = np.array([j.lower_rad for j in config.joints])
        self.upper = np.array([j.upper_rad for j in config.joints])
        self.velocity_limits = np.array([j.velocity_limit_rad_s for j in config.joints])
        for a in (self.lower, self.upper, self.velocity_limits):
            a.setflags(write=False)
        self._lock = threading.RLock()
        self._last_log: ExecutionLog | None = None
        self._closed = True
        self.model_numbers: dict[int, int] = {}
        self._tolerated_bits = sum(1 << STATUS_ERROR_BITS.index(w) for w in config.tolerated_errors)
        self._warned: set[tuple[int, int]] = set()

        self._port = _TimedPort(self.port_name, config.min_packet_timeout_ms)
        self._packet = PacketHandler(config.protocol_version)
        self._open_port()
        self._closed = False
        tune_latency_timer(self.port_name, config.latency_timer_ms)
        try:
            self._connect()
        except BaseException:
            self._release_port()
            raise

    # -- connection ------------------------------------------------------------------------------

    def _open_port(self) -> None:
        import serial

        port = self.port_name
        if not os.path.exists(port):
            raise PortOpenError(
                port,
                "no such device; check that the USB serial adapter is plugged in (ls /dev/ttyUSB* /dev/serial/by-id/)",
            )
        try:
            ok = self._port.setBaudRate(self.config.baudrate)
        except (serial.SerialException, OSError) as e:
            err = getattr(e, "errno", None)
            hint = (
                "permission denied; add your user to the `dialout` group (then log in again) or fix the udev rule"
                if err == errno.EACCES or "Permission denied" in str(e)
                else "check the adapter, and that no other program holds the port"
            )
            raise PortOpenError(port, f"{e}; {hint}") from e
        if not ok:
            raise PortOpenError(port, f"baud rate {self.config.baudrate} was refused")
        # Two programs on one bus garble each other's packets: take the port for ourselves
        # (an advisory lock, as pyserial's exclusive mode and other Dynamixel tools take).
        try:
            fcntl.flock(self._port.ser.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            self._port.closePort()
            raise PortOpenError(port, f"another program holds the port ({e}); close it first") from e

    def _connect(self) -> None:
        answered, missing, errors = [], [], {}
        for sid in self._all_ids:
            model, result, error = self._transact(self._packet.ping, sid)
            if result == COMM_SUCCESS:
                answered.append(sid)
                self.model_numbers[sid] = int(model)
                if self._fatal(sid, error):
                    errors[sid] = error
            else:
                missing.append(sid)
        if missing:
            raise ServoNotFoundError(self.port_name, missing, answered)
        expected = [(j.name, j.id, j.models) for j in self.config.joints]
        if self.config.gripper:
            expected.append(("gripper", self.config.gripper.id, self.config.gripper.models))
        mismatches = [
            (name, sid, self.model_numbers[sid], models)
            for name, sid, models in expected
            if self.model_numbers[sid] not in models
        ]
        if mismatches:
            raise ModelMismatchError(mismatches)
        if errors:
            sid = min(errors)
            raise ServoStatusError(sid, errors[sid], "on ping at start-up")
        # Hold where the arm is before torque comes on, so enabling it makes nothing jump.
        present = self._read_ticks(self._all_ids)
        goals = _goal_map(self._ids, present[: len(self._ids)], _speed_units(self.velocity_limits * 0.2))
        if self.config.gripper:
            g = self.config.gripper
            goals[g.id] = (int(present[-1]), int(_speed_units(np.array(g.speed_rad_s))))
            self._write(g.id, ADDR_TORQUE_LIMIT, 2, round(g.torque_limit_fraction * 1023))
        self._sync_write_goals(goals)
        self.set_torque(True)

    # -- bus primitives --------------------------------------------------------------------------

    def _check(self, sid: int, result: int, error: int, what: str) -> None:
        if result != COMM_SUCCESS:
            raise CommunicationError(
                f"{what} servo {sid} on {self.port_name!r} failed: {self._packet.getTxRxResult(result)}"
            )
        if self._fatal(sid, error):
            raise ServoStatusError(sid, error, f"({what})")

    @contextlib.contextmanager
    def _bus(self):
        """Hold the bus for one transaction; a failing port becomes a CommunicationError."""
        with self._lock:
            try:
                yield
            except (OSError, termios.error) as e:  # pyserial's SerialException is an OSError
                self._port.is_using = False  # the SDK leaves it set when the port raises
                raise CommunicationError(
                    f"the port {self.port_name!r} failed: {e}; was the USB serial adapter unplugged?"
                ) from e

    def _fatal(self, sid: int, error: int) -> bool:
        """Whether a status error byte stops the driver; tolerated bits warn once a servo."""
        if not error:
            return False
        tolerated = error & self._tolerated_bits
        if tolerated and (sid, tolerated) not in self._warned:
            self._warned.add((sid, tolerated))
            warnings.warn(
                f"servo {sid} reports {', '.join(decode_status_error(tolerated))} (tolerated by the config)",
                RuntimeWarning,
                stacklevel=3,
            )
        return bool(error & ~self._tolerated_bits)

    def _transact(self, fn, *args):
        """Run one SDK transaction; repeat it ``retries`` times if the status packet was lost."""
        for _ in range(self.config.retries + 1):
            with self._bus():
                out = fn(self._port, *args)
            # ping, readTxRx and write*TxRx all return (..., result, error).
            if out[-2] not in _RETRYABLE:
                break
        return out

    def _write(self, sid: int, address: int, length: int, value: int, check_status: bool = True) -> None:
        fn = self._packet.write1ByteTxRx if length == 1 else self._packet.write2ByteTxRx
        result, error = self._transact(fn, sid, address, value)
        self._check(sid, result, error if check_status else 0, f"writing address {address} of")

    def _sync_write_goals(self, goals: dict[int, tuple[int, int]]) -> None:
        """One SYNC_WRITE of Goal Position and Moving Speed (4 bytes from address 30)."""
        with self._bus():
            group = GroupSyncWrite(self._port, self._packet, ADDR_GOAL_POSITION, 4)
            for sid, (tick, speed) in goals.items():
                group.addParam(sid, [tick & 0xFF, tick >> 8, speed & 0xFF, speed >> 8])
            result = group.txPacket()
        if result != COMM_SUCCESS:
            raise CommunicationError(
                f"sync write of goals to servos {sorted(goals)} on {self.port_name!r} failed: "
                f"{self._packet.getTxRxResult(result)}"
            )

    def _read_block(self, ids: Sequence[int], address: int, length: int) -> list[list[int]]:
        """``length`` bytes from ``address`` of each servo in ``ids``, their errors checked."""
        if self.config.bulk_read:
            data = self._bulk_read(ids, address, length)
        else:
            data = {}
            for sid in ids:
                raw, result, error = self._transact(self._packet.readTxRx, sid, address, length)
                self._check(sid, result, error, f"reading address {address} of")
                data[sid] = (0, raw)
        out = []
        for sid in ids:
            error, raw = data[sid]
            if self._fatal(sid, error):
                raise ServoStatusError(sid, error, f"(reading address {address})")
            out.append(raw)
        return out

    def _bulk_read(self, ids: Sequence[int], address: int, length: int) -> dict[int, tuple[int, list[int]]]:
        param: list[int] = []
        for sid in ids:
            param += [length, sid, address]
        for _ in range(self.config.retries + 1):
            got: dict[int, tuple[int, list[int]]] = {}
            with self._bus():
                result = self._packet.bulkReadTx(self._port, param, len(param))
                if result != COMM_SUCCESS:
                    self._port.is_using = False
                    raise CommunicationError(
                        f"bulk read request on {self.port_name!r} failed: {self._packet.getTxRxResult(result)}"
                    )
                # The servos answer in the order listed; a silent one silences the rest.
                for _ in ids:
                    rx, result = self._packet.rxPacket(self._port)
                    if result != COMM_SUCCESS:
                        break
                    if rx[2] in ids and rx[3] == length + 2:
                        got[rx[2]] = (rx[4], list(rx[5 : 5 + length]))
            missing = [sid for sid in ids if sid not in got]
            if not missing:
                return got
        raise CommunicationError(
            f"bulk read on {self.port_name!r}: no status from servos {missing} "
            f"(answered: {sorted(got) or 'none'}): {self._packet.getTxRxResult(result)}"
        )

    def _read_ticks(self, ids: Sequence[int]) -> np.ndarray:
        raw = self._read_block(ids, ADDR_PRESENT_POSITION, 2)
        return np.array([r[0] | (r[1] << 8) for r in raw], dtype=np.int64)

    def _read_state(self, ids: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Present ticks and the Moving flags of ``ids``."""
        raw = self._read_block(ids, ADDR_PRESENT_POSITION, _STATE_LENGTH)
        ticks = np.array([r[0] | (r[1] << 8) for r in raw], dtype=np.int64)
        moving = np.array([r[_STATE_LENGTH - 1] for r in raw], dtype=bool)
        return ticks, moving

    def _ensure_open(self) -> None:
        if self._closed:
            raise DriverError(f"the Dynamixel arm on {self.port_name!r} is closed")

    # -- conversions -----------------------------------------------------------------------------

    def q_to_ticks(self, q: np.ndarray) -> np.ndarray:
        """Joint radians (..., n) -> integer servo ticks (..., n)."""
        return _q_to_ticks(q, self._zero, self._sign)

    def ticks_to_q(self, ticks: np.ndarray) -> np.ndarray:
        """Servo ticks (..., n) -> joint radians (..., n)."""
        return _ticks_to_q(ticks, self._zero, self._sign)

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        n = len(self.joint_names)
        if q.shape != (n,):
            raise ConfigurationError(f"q must have shape ({n},) for the Dynamixel arm, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ConfigurationError(f"q must be finite, got {q}")
        bad = np.flatnonzero((q < self.lower - _LIMIT_TOL_RAD) | (q > self.upper + _LIMIT_TOL_RAD))
        if bad.size:
            detail = ", ".join(
                f"{self.joint_names[j]} = {q[j]:.4f} not in [{self.lower[j]:.4f}, {self.upper[j]:.4f}]" for j in bad
            )
            raise ConfigurationError(f"goal outside the joint limits: {detail}")
        return q

    # -- the Arm protocol ------------------------------------------------------------------------

    def read_q(self) -> np.ndarray:
        """Measured joint positions (n,) in radians (one bulk read)."""
        self._ensure_open()
        return self.ticks_to_q(self._read_ticks(self._ids))

    def set_torque(self, on: bool) -> None:
        """Enable or release the torque of every servo (joints and gripper), each confirmed."""
        self._ensure_open()
        for sid in self._all_ids:
            self._write(sid, ADDR_TORQUE_ENABLE, 1, 1 if on else 0)

    def move_to(self, q: np.ndarray, speed_scale: float = 0.5) -> None:
        """Go to ``q`` with every joint arriving together; block until there.

        The joint that needs longest moves at ``speed_scale`` times its velocity limit, the
        others slower; each servo runs its own constant-speed profile to the goal.

        Raises:
            ConfigurationError: ``q`` malformed or outside the joint limits, or a bad speed_scale.
            MotionTimeoutError: not there within the nominal time plus settle_timeout_s (the
                arm is stopped where it is).
        """
        self._ensure_open()
        q = self._check_q(q)
        if not 0.0 < speed_scale <= 1.0:
            raise ConfigurationError(f"speed_scale must be in (0, 1], got {speed_scale}")
        goal = self.q_to_ticks(q)
        start = self._read_ticks(self._ids)
        dq = np.abs(goal - start) * RAD_PER_TICK
        duration = float(np.max(dq / (self.velocity_limits * speed_scale)))
        speeds = _speed_units(dq / duration) if duration > 0 else np.ones(len(goal), dtype=np.int64)
        self._sync_write_goals(_goal_map(self._ids, goal, speeds))
        self._wait_settled(goal, duration + self.config.settle_timeout_s, "move_to")

    def execute(self, trajectory: JointTrajectory) -> None:
        """Stream ``trajectory`` at ``config.rate_hz``; block until the arm settles at its end.

        Each cycle sends the next sample as the goal with, per joint, the Moving Speed that
        covers the step in one period, then reads the present positions to watch tracking.
        What was sent and read is kept in :attr:`last_execution`.

        Raises:
            ConfigurationError: a sample outside the joint limits.
            TrajectoryError: wrong number of joints, speeds above the velocity limits, or a
                start far from the arm's present position.
            TrackingError: a joint lagged its command by more than max_tracking_error_rad (the
                arm is stopped where it is).
            MotionTimeoutError: the arm did not settle at the end (it is stopped where it is).
        """
        self._ensure_open()
        cfg = self.config
        n = len(self.joint_names)
        if trajectory.dof != n:
            raise TrajectoryError(f"trajectory has {trajectory.dof} joints, the Dynamixel arm has {n}")
        out = (trajectory.q < self.lower - _LIMIT_TOL_RAD) | (trajectory.q > self.upper + _LIMIT_TOL_RAD)
        if np.any(out):
            k, j = np.argwhere(out)[0]
            raise ConfigurationError(
                f"trajectory sample {k} puts {self.joint_names[j]} "
                f"at {trajectory.q[k, j]:.4f} rad, "
                f"outside [{self.lower[j]:.4f}, {self.upper[j]:.4f}]"
            )
        vmax = trajectory.max_velocity()
        fast = np.flatnonzero(vmax > self.velocity_limits * (1.0 + cfg.velocity_tolerance))
        if fast.size:
            detail = ", ".join(
                f"{self.joint_names[j]} {vmax[j]:.3f} > {self.velocity_limits[j]:.3f} rad/s" for j in fast
            )
            raise TrajectoryError(f"trajectory exceeds the velocity limits: {detail}")
        q_now = self.read_q()
        gap = np.abs(trajectory.q[0] - q_now)
        if np.max(gap) > cfg.start_tolerance_rad:
            j = int(np.argmax(gap))
            raise TrajectoryError(
                f"trajectory starts {gap[j]:.3f} rad from the arm at {self.joint_names[j]} "
                f"(tolerance {cfg.start_tolerance_rad} rad): move_to(trajectory.q[0]) first"
            )

        period = 1.0 / cfg.rate_hz
        steps = max(1, math.ceil(trajectory.duration_s / period - 1e-9))
        t_next = np.minimum(np.arange(1, steps + 1) * period, trajectory.duration_s)
        targets = self.q_to_ticks(trajectory.sample(t_next))  # (steps, n)
        t_prev = np.concatenate([[0.0], t_next[:-1]])
        prev = np.vstack([self.q_to_ticks(q_now), targets[:-1]])
        # A zero-length trajectory (one sample) gets one period to reach its point.
        step_s = np.maximum(t_next - t_prev, period if trajectory.duration_s == 0 else 1e-9)
        speeds = _speed_units(np.abs(targets - prev) * RAD_PER_TICK / step_s[:, None])

        log_t, log_cmd, log_meas = [], [], []
        t0 = time.perf_counter()
        for k in range(steps):
            delay = t0 + t_prev[k] - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            measured = self._read_ticks(self._ids)
            # The servo should be at the goal sent last cycle; allow one step of slack on top
            # of the configured error, since a position loop lags more the faster it moves.
            lag = np.abs(measured - prev[k]) * RAD_PER_TICK
            allowed = cfg.max_tracking_error_rad + np.abs(targets[k] - prev[k]) * RAD_PER_TICK
            if np.any(lag > allowed):
                self._hold(measured)
                j = int(np.argmax(lag - allowed))
                raise TrackingError(
                    f"{self.joint_names[j]} lags its command by {lag[j]:.3f} rad "
                    f"at t = {t_prev[k]:.2f} s "
                    f"(limit {allowed[j]:.3f} rad): blocked or overloaded? "
                    "The arm was stopped."
                )
            self._sync_write_goals(_goal_map(self._ids, targets[k], speeds[k]))
            log_t.append(time.perf_counter() - t0)
            log_cmd.append(targets[k])
            log_meas.append(measured)
        # The last step's speed is the trajectory's own, near zero where it ends at rest: a servo
        # that lags would crawl to the goal. Resend the goal at a settling speed.
        self._sync_write_goals(_goal_map(self._ids, targets[-1], _speed_units(self.velocity_limits * 0.2)))
        remaining = trajectory.duration_s - (time.perf_counter() - t0)
        self._wait_settled(targets[-1], max(remaining, 0.0) + cfg.settle_timeout_s, "execute")
        self._last_log = ExecutionLog(
            np.array(log_t), self.ticks_to_q(np.array(log_cmd)), self.ticks_to_q(np.array(log_meas))
        )

    @property
    def last_execution(self) -> ExecutionLog | None:
        """Commanded and measured positions of the last completed :meth:`execute`."""
        return self._last_log

    def _hold(self, ticks: np.ndarray) -> None:
        speeds = _speed_units(self.velocity_limits * 0.2)
        self._sync_write_goals(_goal_map(self._ids, ticks, speeds))

    def _wait_settled(self, goal: np.ndarray, timeout_s: float, what: str) -> np.ndarray:
        """Poll until every joint is within tolerance of ``goal`` and stopped; return the ticks."""
        ids = self._ids
        tol = self.config.goal_tolerance_ticks
        deadline = time.perf_counter() + timeout_s
        while True:
            ticks, moving = self._read_state(ids)
            near = np.abs(ticks - goal) <= tol
            if np.all(near) and not np.any(moving):
                return ticks
            if time.perf_counter() > deadline:
                if np.all(near):  # arrived, the servo hunts around the goal: good enough
                    return ticks
                far = [f"servo {ids[i]}: at {ticks[i]}, goal {goal[i]}" for i in np.flatnonzero(~near)]
                self._hold(ticks)  # stop pushing against whatever holds the arm
                raise MotionTimeoutError(
                    f"{what}: not at the goal after {timeout_s:.2f} s ({'; '.join(far)}); "
                    "blocked or overloaded? The arm was stopped."
                )
            time.sleep(0.005)

    # -- gripper ---------------------------------------------------------------------------------

    def _gripper(self) -> GripperServoConfig:
        if self.config.gripper is None:
            raise DriverError("the Dynamixel config has no gripper")
        return self.config.gripper

    def gripper_move(self, width_m: float) -> float:
        """Open the fingers to ``width_m``; block until there or stalled on an object.

        Returns:
            The measured opening (m).

        Raises:
            ConfigurationError: width outside [0, open_width_m].
        """
        self._ensure_open()
        g = self._gripper()
        if not 0.0 <= width_m <= g.open_width_m:
            raise ConfigurationError(f"gripper width must be in [0, {g.open_width_m}] m, got {width_m}")
        goal = g.ticks(width_m)
        start = int(self._read_ticks([g.id])[0])
        speed = int(_speed_units(np.array(g.speed_rad_s)))
        self._sync_write_goals({g.id: (goal, speed)})
        duration = abs(goal - start) * RAD_PER_TICK / g.speed_rad_s
        deadline = time.perf_counter() + duration + self.config.settle_timeout_s
        last, still_since = start, time.perf_counter()
        while True:
            (tick,), (moving,) = self._read_state([g.id])
            now = time.perf_counter()
            if abs(tick - goal) <= self.config.goal_tolerance_ticks and not moving:
                break
            if abs(tick - last) > 1:
                last, still_since = tick, now
            elif now - still_since > 0.25:
                break  # stalled on an object: the fingers hold it at the torque limit
            if now > deadline:
                raise MotionTimeoutError(
                    f"gripper (servo {g.id}) did not reach {width_m} m: at tick {tick}, goal {goal}"
                )
            time.sleep(0.005)
        return g.width_m(int(tick))

    def gripper_open(self) -> None:
        self.gripper_move(self._gripper().open_width_m)

    def gripper_close(self) -> None:
        self.gripper_move(0.0)

    def gripper_width(self) -> float:
        """Measured opening between the fingers, metres."""
        self._ensure_open()
        g = self._gripper()
        return g.width_m(int(self._read_ticks([g.id])[0]))

    # -- shutdown --------------------------------------------------------------------------------

    def close(self) -> None:
        """Torque off (if configured) and release the port; safe to call more than once."""
        if self._closed:
            return
        try:
            if self.config.torque_off_on_close:
                failed = []
                for sid in self._all_ids:
                    try:
                        # A servo in alarm (overload, ...) still takes the write: only a lost
                        # status means the torque may still be on.
                        self._write(sid, ADDR_TORQUE_ENABLE, 1, 0, check_status=False)
                    except DriverError as e:
                        failed.append(f"{sid}: {e}")
                if failed:
                    warnings.warn(
                        f"could not release torque on servos ({'; '.join(failed)})",
                        RuntimeWarning,
                        stacklevel=2,
                    )
        finally:
            self._release_port()

    def _release_port(self) -> None:
        self._closed = True
        if self._port.ser is not None and self._port.is_open:
            self._port.closePort()

    def __enter__(self) -> DynamixelArm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"DynamixelArm({self.port_name!r}, joints={list(self.joint_names)}, {state})"
