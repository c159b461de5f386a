"""A Dynamixel Protocol 1.0 bus emulator on a pseudo-terminal.

A child process owns the master side of a pty and answers instruction packets the
way a chain of MX-series servos does; the slave side (:attr:`EmulatedBus.port_name`)
is an ordinary tty that pyserial, the real ``dynamixel-sdk`` and
:class:`robot.dynamixel.DynamixelArm` open like ``/dev/ttyUSB0``. Tests use it to
drive the driver end to end without hardware.

What is emulated: PING, READ_DATA, WRITE_DATA, REG_WRITE/ACTION, SYNC_WRITE and
BULK_READ (the listed servos answer in order and, as on a real bus, a servo that
does not answer silences the ones after it); a 74-byte MX control table per servo;
checksums and status error bits; and motion of each torqued servo toward its goal
position at its Moving Speed (0.114 rpm a unit, 0 = the model's no-load speed), with
infinite acceleration and no load. Faults can be injected: error bits, a blocked joint.
Not emulated: changing a servo's ID or baud rate, status return levels below 1,
return delay times, multi-turn and wheel modes.
"""

from __future__ import annotations

import json
import math
import os
import select
import socket
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

__all__ = ["EmulatedBus"]

# Protocol 1.0 instructions and the broadcast id.
_PING, _READ, _WRITE, _REG_WRITE, _ACTION = 0x01, 0x02, 0x03, 0x04, 0x05
_SYNC_WRITE, _BULK_READ = 0x83, 0x92
_BROADCAST = 0xFE

# Status error bits.
_ERR_RANGE, _ERR_CHECKSUM, _ERR_INSTRUCTION = 0x08, 0x10, 0x40

# MX-series control table (Protocol 1.0).
_TABLE_SIZE = 74
_MODEL, _FIRMWARE, _ID, _BAUD, _RETURN_DELAY = 0, 2, 3, 4, 5
_CW_LIMIT, _CCW_LIMIT, _TEMP_LIMIT, _MIN_VOLT, _MAX_VOLT, _MAX_TORQUE = 6, 8, 11, 12, 13, 14
_STATUS_RETURN, _ALARM_LED, _SHUTDOWN = 16, 17, 18
_TORQUE_ENABLE, _D_GAIN, _I_GAIN, _P_GAIN = 24, 26, 27, 28
_GOAL_POSITION, _MOVING_SPEED, _TORQUE_LIMIT = 30, 32, 34
_PRESENT_POSITION, _PRESENT_SPEED, _PRESENT_LOAD = 36, 38, 40
_PRESENT_VOLTAGE, _PRESENT_TEMPERATURE, _REGISTERED, _MOVING, _LOCK, _PUNCH = 42, 43, 44, 46, 47, 48
# Addresses the host may write: the rest is read-only (model, firmware, present values), and
# changing a servo's ID or baud rate is not emulated (refused with a range error).
_WRITABLE = frozenset(range(_RETURN_DELAY, 36)) | frozenset(range(_LOCK, _TABLE_SIZE))

_TICKS_PER_REV = 4096
_SPEED_UNIT_RPM = 0.114
# No-load speed at 12 V (rpm) by model number: MX-28, MX-64, MX-106; others get MX-28's.
_NO_LOAD_RPM = {29: 55.0, 310: 63.0, 320: 45.0}


def _checksum(body: bytes | bytearray) -> int:
    return (~sum(body)) & 0xFF


def _status_packet(servo_id: int, error: int, params: bytes | bytearray = b"") -> bytes:
    body = bytes([servo_id, len(params) + 2, error]) + bytes(params)
    return b"\xff\xff" + body + bytes([_checksum(body)])


@dataclass
class _Servo:
    """One emulated servo: its control table and a continuous position in ticks."""

    model_number: int
    position: float
    table: bytearray = field(default_factory=lambda: bytearray(_TABLE_SIZE))
    error_bits: int = 0
    blocked: bool = False
    registered: tuple[int, bytes] | None = None

    def word(self, address: int) -> int:
        return self.table[address] | (self.table[address + 1] << 8)

    def set_word(self, address: int, value: int) -> None:
        self.table[address] = value & 0xFF
        self.table[address + 1] = (value >> 8) & 0xFF

    def max_speed_ticks_s(self) -> float:
        return _NO_LOAD_RPM.get(self.model_number, 55.0) * _TICKS_PER_REV / 60.0

    def advance(self, dt_s: float) -> None:
        """Move toward the goal for ``dt_s`` of emulated time and refresh the present values."""
        goal = float(self.word(_GOAL_POSITION))
        units = self.word(_MOVING_SPEED) & 0x3FF
        max_speed = self.max_speed_ticks_s()
        commanded = units * _SPEED_UNIT_RPM * _TICKS_PER_REV / 60.0
        speed = max_speed if units == 0 else min(commanded, max_speed)
        moving = False
        if self.blocked:
            moving = bool(self.table[_TORQUE_ENABLE]) and round(goal) != round(self.position)
        elif self.table[_TORQUE_ENABLE] and dt_s > 0.0:
            delta = goal - self.position
            step = speed * dt_s
            if abs(delta) <= step:
                self.position = goal
            else:
                self.position += math.copysign(step, delta)
                moving = True
        present = min(max(round(self.position), 0), _TICKS_PER_REV - 1)
        self.set_word(_PRESENT_POSITION, present)
        # Present speed: 10-bit magnitude, bit 10 set for clockwise (decreasing ticks).
        if moving and not self.blocked:
            magnitude = min(round(speed * 60.0 / (_TICKS_PER_REV * _SPEED_UNIT_RPM)), 1023)
            direction = 0x400 if goal < self.position else 0
            self.set_word(_PRESENT_SPEED, magnitude | direction)
        else:
            self.set_word(_PRESENT_SPEED, 0)
        self.table[_MOVING] = 1 if moving else 0


class _Bus:
    """The servos and the protocol: bytes in, status packets out (no I/O, no threads)."""

    def __init__(
        self,
        servos: Mapping[int, int],
        initial_ticks: Mapping[int, int],
        time_scale: float,
        voltage_v: float,
        temperature_c: float,
    ):
        self._time_scale = time_scale
        self._servos: dict[int, _Servo] = {}
        for servo_id, model in servos.items():
            servo = _Servo(model_number=int(model), position=float(initial_ticks.get(servo_id, 2048)))
            self._init_table(servo, int(servo_id), voltage_v, temperature_c)
            self._servos[int(servo_id)] = servo
        self._last_advance_s = time.monotonic()
        self._rx = bytearray()
        self.packets_handled = 0

    @staticmethod
    def _init_table(servo: _Servo, servo_id: int, voltage_v: float, temperature_c: float) -> None:
        tick = round(servo.position)
        servo.set_word(_MODEL, servo.model_number)
        servo.table[_FIRMWARE] = 36
        servo.table[_ID] = servo_id
        servo.table[_BAUD] = 1  # 1 Mbaud
        servo.table[_RETURN_DELAY] = 0
        servo.set_word(_CW_LIMIT, 0)
        servo.set_word(_CCW_LIMIT, _TICKS_PER_REV - 1)
        servo.table[_TEMP_LIMIT] = 80
        servo.table[_MIN_VOLT], servo.table[_MAX_VOLT] = 60, 160
        servo.set_word(_MAX_TORQUE, 1023)
        servo.table[_STATUS_RETURN] = 2
        servo.table[_ALARM_LED] = servo.table[_SHUTDOWN] = 0x24
        servo.table[_P_GAIN] = 32
        # A servo powers up holding no torque with its goal at the present position.
        servo.set_word(_GOAL_POSITION, tick)
        servo.set_word(_TORQUE_LIMIT, 1023)
        servo.set_word(_PRESENT_POSITION, tick)
        servo.table[_PRESENT_VOLTAGE] = round(voltage_v * 10)
        servo.table[_PRESENT_TEMPERATURE] = round(temperature_c)
        servo.set_word(_PUNCH, 32)

    def feed(self, data: bytes) -> list[bytes]:
        """Take bytes from the host; return the status packets to send back, in order."""
        self._rx.extend(data)
        return self._parse()

    def control(self, op: str, servo_id: int | None = None, **kw: int) -> int | None:
        """Inspection and fault injection for the host side (see :class:`EmulatedBus`)."""
        if op == "packets_handled":
            return self.packets_handled
        self._advance()
        servo = self._servos[servo_id]
        if op == "register":
            data = servo.table[kw["address"] : kw["address"] + kw["length"]]
            return int.from_bytes(bytes(data), "little")
        if op == "set_position":
            servo.position = float(kw["ticks"])
            if kw["goal_follows"]:
                servo.set_word(_GOAL_POSITION, int(kw["ticks"]))
            servo.advance(0.0)
        elif op == "set_blocked":
            servo.blocked = bool(kw["blocked"])
        elif op == "set_error":
            servo.error_bits = int(kw["bits"]) & 0x7F
        else:
            raise ValueError(f"unknown emulator control {op!r}")
        return None

    def _advance(self) -> None:
        now = time.monotonic()
        dt = (now - self._last_advance_s) * self._time_scale
        self._last_advance_s = now
        for servo in self._servos.values():
            servo.advance(dt)

    def _parse(self) -> list[bytes]:
        """Take every complete instruction packet off the receive buffer; return the replies."""
        replies: list[bytes] = []
        buf = self._rx
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                # Keep a trailing 0xFF: it may be the first half of the next header.
                del buf[: max(len(buf) - 1, 0) if buf.endswith(b"\xff") else len(buf)]
                return replies
            del buf[:start]
            if len(buf) < 4:
                return replies
            servo_id, length = buf[2], buf[3]
            if servo_id == 0xFF or length < 2:
                del buf[:1]  # a third 0xFF, or a length no packet has: resynchronise
                continue
            if len(buf) < length + 4:
                return replies
            packet = bytes(buf[: length + 4])
            del buf[: length + 4]
            self._advance()
            replies.extend(self._handle(packet))
            self.packets_handled += 1

    def _handle(self, packet: bytes) -> list[bytes]:
        servo_id, instruction, params = packet[2], packet[4], packet[5:-1]
        servo = self._servos.get(servo_id)
        if _checksum(packet[2:-1]) != packet[-1]:
            return [] if servo is None else [self._status(servo_id, servo, _ERR_CHECKSUM)]
        if servo_id == _BROADCAST:
            return self._broadcast(instruction, params)
        if servo is None:
            return []
        if instruction == _PING:
            return [self._status(servo_id, servo)]
        if instruction == _READ:
            return [self._read(servo_id, servo, params)]
        if instruction in (_WRITE, _REG_WRITE):
            return self._write_data(servo_id, servo, params, deferred=instruction == _REG_WRITE)
        if instruction == _ACTION:
            self._action(servo)
            return self._reply_if_asked(servo_id, servo)
        return [self._status(servo_id, servo, _ERR_INSTRUCTION)]

    def _status(self, servo_id: int, servo: _Servo, error: int = 0, params: bytes = b"") -> bytes:
        return _status_packet(servo_id, (servo.error_bits | error) & 0x7F, params)

    def _reply_if_asked(self, servo_id: int, servo: _Servo, error: int = 0) -> list[bytes]:
        # Status return level 2 answers everything; 1 answers only PING and READ.
        return [self._status(servo_id, servo, error)] if servo.table[_STATUS_RETURN] >= 2 else []

    def _read(self, servo_id: int, servo: _Servo, params: bytes) -> bytes:
        if len(params) != 2:
            return self._status(servo_id, servo, _ERR_INSTRUCTION)
        address, length = params
        if address + length > _TABLE_SIZE or length == 0:
            return self._status(servo_id, servo, _ERR_RANGE)
        return self._status(servo_id, servo, 0, bytes(servo.table[address : address + length]))

    def _store(self, servo: _Servo, address: int, data: bytes) -> int:
        """Write ``data`` at ``address``; return the error bits (0 when accepted)."""
        if not data or address + len(data) > _TABLE_SIZE:
            return _ERR_RANGE
        if any(a not in _WRITABLE for a in range(address, address + len(data))):
            return _ERR_RANGE
        staged = bytearray(servo.table)
        staged[address : address + len(data)] = data
        goal = staged[_GOAL_POSITION] | (staged[_GOAL_POSITION + 1] << 8)
        speed = staged[_MOVING_SPEED] | (staged[_MOVING_SPEED + 1] << 8)
        if goal >= _TICKS_PER_REV or speed > 1023 or staged[_TORQUE_ENABLE] > 1:
            return _ERR_RANGE
        servo.table[address : address + len(data)] = data
        return 0

    def _write_data(self, servo_id: int, servo: _Servo, params: bytes, *, deferred: bool) -> list[bytes]:
        if len(params) < 2:
            return [self._status(servo_id, servo, _ERR_INSTRUCTION)]
        address, data = params[0], bytes(params[1:])
        if deferred:
            servo.registered = (address, data)
            servo.table[_REGISTERED] = 1
            return self._reply_if_asked(servo_id, servo)
        return self._reply_if_asked(servo_id, servo, self._store(servo, address, data))

    def _action(self, servo: _Servo) -> None:
        if servo.registered is not None:
            self._store(servo, *servo.registered)
            servo.registered = None
            servo.table[_REGISTERED] = 0

    def _broadcast(self, instruction: int, params: bytes) -> list[bytes]:
        if instruction == _BULK_READ and len(params) >= 1:
            return self._bulk_read(params[1:])
        if instruction == _SYNC_WRITE and len(params) >= 2:
            address, length = params[0], params[1]
            body = params[2:]
            for k in range(0, len(body) - length, length + 1):
                servo = self._servos.get(body[k])
                if servo is not None:
                    self._store(servo, address, bytes(body[k + 1 : k + 1 + length]))
        elif instruction == _ACTION:
            for servo in self._servos.values():
                self._action(servo)
        elif instruction == _WRITE and len(params) >= 2:
            for servo in self._servos.values():
                self._store(servo, params[0], bytes(params[1:]))
        return []

    def _bulk_read(self, body: bytes) -> list[bytes]:
        # Each servo answers after the one listed before it; a silent servo silences the rest.
        replies: list[bytes] = []
        for k in range(0, len(body) - 2, 3):
            length, servo_id, address = body[k], body[k + 1], body[k + 2]
            servo = self._servos.get(servo_id)
            if servo is None:
                break
            replies.append(self._read(servo_id, servo, bytes([address, length])))
        return replies


# ---------------------------------------------------------------------------------- the server


def _serve(master: int, ctrl: socket.socket, bus: _Bus) -> None:
    """Answer the host on ``master`` and control requests on ``ctrl`` until told to stop."""
    os.set_blocking(master, False)
    ctrl_in = ctrl.makefile("rb")
    while True:
        readable, _, _ = select.select([master, ctrl], [], [])
        if master in readable:
            try:
                chunk = os.read(master, 4096)
            except BlockingIOError:
                chunk = b""
            for reply in bus.feed(chunk):
                _write_all(master, reply)
        if ctrl in readable:
            line = ctrl_in.readline()
            if not line:
                return  # the owner is gone
            request = json.loads(line)
            if request["op"] == "stop":
                ctrl.sendall(b'{"ok": null}\n')
                return
            try:
                reply = {"ok": bus.control(**request)}
            except (KeyError, ValueError) as e:
                reply = {"error": f"{type(e).__name__}: {e}"}
            ctrl.sendall(json.dumps(reply).encode() + b"\n")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            view = view[os.write(fd, view) :]
        except BlockingIOError:
            select.select([], [fd], [], 0.05)


def _main(argv: list[str]) -> int:
    spec = json.loads(argv[1])
    bus = _Bus(
        {int(k): v for k, v in spec["servos"].items()},
        {int(k): v for k, v in spec["initial_ticks"].items()},
        spec["time_scale"],
        spec["voltage_v"],
        spec["temperature_c"],
    )
    ctrl = socket.socket(fileno=spec["ctrl"])
    ctrl.sendall(b'{"ok": "ready"}\n')
    # spec["slave"] stays open here: a pty whose slave has no open descriptor makes reads on
    # the master fail (EIO) between the driver closing the port and opening it again.
    _serve(spec["master"], ctrl, bus)
    return 0


# ---------------------------------------------------------------------------------- the owner


class EmulatedBus:
    """A Protocol 1.0 Dynamixel bus on a pseudo-terminal, served by a child process.

    The servos live in a separate Python process so that the driver's busy-waiting reads
    (dynamixel-sdk polls the port) never compete with the emulator for one interpreter
    lock: the bus answers as promptly as real servos, even on a loaded machine.

    Example:
        >>> config = DynamixelConfig.from_yaml()                      # doctest: +SKIP
        >>> with EmulatedBus.matching(config) as bus, DynamixelArm(bus.port_name, config) as arm:
        ...     arm.execute(trajectory)

    Args:
        servos: servo id (0-252) -> model number (MX-28 = 29, MX-64 = 310, MX-106 = 320).
        initial_ticks: optional servo id -> present position at power-up (default 2048).
        time_scale: emulated seconds per wall-clock second for the motion (1 = real time;
            larger values make servos move faster than the commanded speed would).
        voltage_v: what Present Voltage reports.
        temperature_c: what Present Temperature reports.

    Raises:
        ValueError: an id outside 0-252, a tick outside 0-4095 or a non-positive time scale.
    """

    def __init__(
        self,
        servos: Mapping[int, int],
        *,
        initial_ticks: Mapping[int, int] | None = None,
        time_scale: float = 1.0,
        voltage_v: float = 12.0,
        temperature_c: float = 35.0,
    ):
        if not servos:
            raise ValueError("an emulated bus needs at least one servo")
        bad_ids = sorted(i for i in servos if not 0 <= int(i) <= 252)
        if bad_ids:
            raise ValueError(f"servo ids must be in 0-252, got {bad_ids}")
        initial_ticks = dict(initial_ticks or {})
        unknown = sorted(set(initial_ticks) - set(servos))
        if unknown:
            raise ValueError(f"initial_ticks for ids not on the bus: {unknown}")
        bad_ticks = {i: t for i, t in initial_ticks.items() if not 0 <= int(t) < _TICKS_PER_REV}
        if bad_ticks:
            raise ValueError(f"initial ticks must be in 0-4095, got {bad_ticks}")
        if not time_scale > 0.0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        self._spec = {
            "servos": {int(k): int(v) for k, v in servos.items()},
            "initial_ticks": {int(k): int(v) for k, v in initial_ticks.items()},
            "time_scale": float(time_scale),
            "voltage_v": float(voltage_v),
            "temperature_c": float(temperature_c),
        }
        self._lock = threading.Lock()
        self._process: subprocess.Popen | None = None
        self._ctrl: socket.socket | None = None
        self._ctrl_in = None
        self._port_name: str | None = None

    @classmethod
    def matching(cls, config, q: Sequence[float] | None = None, **kwargs) -> EmulatedBus:
        """A bus holding the servos a :class:`robot.dynamixel.DynamixelConfig` expects.

        Args:
            config: the driver's config (each servo gets the first model it accepts).
            q: joint radians the arm powers up at (config order); default all zero. The
                gripper powers up open.
            **kwargs: passed on (``time_scale``, ``voltage_v``, ...).
        """
        q = [0.0] * len(config.joints) if q is None else list(q)
        ticks = {j.id: int(t) for j, t in zip(config.joints, config.q_to_ticks(q), strict=True)}
        if config.gripper is not None:
            ticks[config.gripper.id] = config.gripper.open_tick
        return cls(config.servo_models(), initial_ticks=ticks, **kwargs)

    # ------------------------------------------------------------------ lifecycle

    @property
    def port_name(self) -> str:
        """The slave tty path (e.g. ``/dev/pts/3``) to hand to the driver, while running."""
        if self._port_name is None:
            raise RuntimeError("the emulated bus is not running: call start() or use `with`")
        return self._port_name

    @property
    def running(self) -> bool:
        return self._process is not None

    def start(self, timeout_s: float = 10.0) -> EmulatedBus:
        """Open the pty, start the servos' process and wait until it answers; returns self."""
        if self._process is not None:
            return self
        master, slave = os.openpty()
        mine, theirs = socket.socketpair()
        try:
            # Raw both ways, so every byte value passes untouched before pyserial configures it.
            tty.setraw(slave)
            tty.setraw(master)
            port_name = os.ttyname(slave)
            spec = dict(self._spec, master=master, slave=slave, ctrl=theirs.fileno())
            # Run this file as a script: it imports only the standard library, so the child
            # starts in milliseconds and loads nothing of the project.
            self._process = subprocess.Popen(
                [sys.executable, "-I", os.path.abspath(__file__), json.dumps(spec)],
                pass_fds=(master, slave, theirs.fileno()),
                stdin=subprocess.DEVNULL,
            )
        except BaseException:
            mine.close()
            raise
        finally:
            # The child holds its own copies; the owner keeps only the control socket.
            os.close(master)
            os.close(slave)
            theirs.close()
        self._ctrl, self._ctrl_in = mine, mine.makefile("rb")
        mine.settimeout(timeout_s)
        try:
            if self._receive() != "ready":
                raise RuntimeError("the emulated bus process did not start")
        except BaseException:
            self._shutdown(kill=True)
            raise
        self._port_name = port_name
        return self

    def stop(self) -> None:
        """Stop the servos' process and release the pty; safe to call twice."""
        if self._process is None:
            return
        try:
            with self._lock:
                self._ctrl.sendall(b'{"op": "stop"}\n')
                self._receive()
        except (OSError, RuntimeError, ValueError):
            self._shutdown(kill=True)
            return
        self._shutdown(kill=False)

    def _shutdown(self, kill: bool) -> None:
        process, self._process = self._process, None
        if kill:
            process.kill()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        if self._ctrl_in is not None:
            self._ctrl_in.close()
        if self._ctrl is not None:
            self._ctrl.close()
        self._ctrl = self._ctrl_in = None
        self._port_name = None

    def __enter__(self) -> EmulatedBus:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ inspection and faults

    def _receive(self):
        line = self._ctrl_in.readline()
        if not line:
            raise RuntimeError("the emulated bus process exited")
        reply = json.loads(line)
        if "error" in reply:
            raise ValueError(reply["error"])
        return reply["ok"]

    def _call(self, op: str, servo_id: int | None = None, **kw: int | bool):
        if self._process is None:
            raise RuntimeError("the emulated bus is not running")
        if servo_id is not None and servo_id not in self._spec["servos"]:
            raise ValueError(f"no servo {servo_id} on the bus; ids: {self.servo_ids}")
        with self._lock:
            self._ctrl.sendall(json.dumps(dict(op=op, servo_id=servo_id, **kw)).encode() + b"\n")
            return self._receive()

    @property
    def servo_ids(self) -> tuple[int, ...]:
        return tuple(sorted(self._spec["servos"]))

    @property
    def packets_handled(self) -> int:
        """Instruction packets the bus has processed so far (a diagnostic)."""
        return self._call("packets_handled")

    def register(self, servo_id: int, address: int, length: int = 1) -> int:
        """Little-endian value of ``length`` bytes at ``address`` of a servo's control table.

        Control requests are served in order with the bus traffic the servos have already
        received; a broadcast the host has just sent may still be in flight.
        """
        return self._call("register", servo_id, address=int(address), length=int(length))

    def present_ticks(self, servo_id: int) -> int:
        """Present position of a servo (ticks), advanced to now."""
        return self.register(servo_id, _PRESENT_POSITION, 2)

    def goal_ticks(self, servo_id: int) -> int:
        return self.register(servo_id, _GOAL_POSITION, 2)

    def set_position(self, servo_id: int, ticks: int, *, goal_follows: bool = True) -> None:
        """Put a servo at ``ticks``, as if moved by hand with torque off.

        With ``goal_follows=False`` its Goal Position keeps the old value, as after a move by
        hand: enabling torque then would jump back unless the host writes a goal first.
        """
        if not 0 <= int(ticks) < _TICKS_PER_REV:
            raise ValueError(f"ticks must be in 0-4095, got {ticks}")
        self._call("set_position", servo_id, ticks=int(ticks), goal_follows=bool(goal_follows))

    def set_blocked(self, servo_id: int, blocked: bool = True) -> None:
        """Hold a servo where it is whatever its goal, as a joint stuck against an obstacle."""
        self._call("set_blocked", servo_id, blocked=bool(blocked))

    def set_error(self, servo_id: int, bits: int) -> None:
        """Make a servo report status error ``bits`` (e.g. 0x20 overload) in every status packet."""
        self._call("set_error", servo_id, bits=int(bits))


if __name__ == "__main__":
    sys.exit(_main(sys.argv))
