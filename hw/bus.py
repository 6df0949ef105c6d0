"""The servo bus: registers and ticks over the real ``dynamixel_sdk`` (Protocol 2.0).

``MotorBus`` names servos by joint (or ID) and registers by name
(:mod:`jenkins_env.hw.control_table`), and turns the SDK's result and error codes into
exceptions that name the servo, the joint and the Dynamixel error. It knows nothing of
radians; :mod:`jenkins_env.hw.follower` does the conversion.

Retries (documented behaviour): a read that times out or returns a corrupted or short
status packet, or that the servo reports as a CRC error, is retried ``retries`` times before
``ServoNoReply`` / ``ServoCorruptReply`` is raised. A reply that arrives later than the
SDK's packet timeout (about 34 ms, see ``latency_ms``) counts as no reply; if it arrives
during the retry it is taken as the retry's answer (same servo, same register), and if it
arrives after the last try it is flushed before the next instruction. A status error (range, limit, access)
is not retried (``ServoStatusError``), nor is the hardware-alert bit (``HardwareAlert``:
reboot the servo after fixing the cause). Sync writes have no reply and cannot fail on the
bus side. Every call holds a lock, so a watchdog thread may share the bus.
"""

from __future__ import annotations

import contextlib
import select
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import dynamixel_sdk as sdk
import serial

from jenkins_env.constants import JOINT_NAMES
from jenkins_env.errors import JenkinsError

from .control_table import (
    BAUD_RATE_VALUES,
    DEFAULT_BAUDRATE,
    MODEL_NUMBERS,
    SERVO_IDS,
    Register,
    arm_models,
    model_name,
    register,
)
from .protocol import ERR_ALERT_BIT, ERR_CRC, describe_error

HARDWARE_ERROR_BITS: dict[int, str] = {
    0: "input voltage out of range",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
"""Bits of the Hardware Error Status register (address 70)."""

DEFAULT_LATENCY_MS: float = float(sdk.port_handler.LATENCY_TIMER)
"""The SDK's USB latency timer (ms): status packets are awaited about twice this long."""

_RETRIABLE = (sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT, sdk.COMM_RX_FAIL)
_SDK_FAILURES = (OSError, serial.SerialException, IndexError, ValueError, TypeError)


class BusError(JenkinsError, RuntimeError):
    """Communication with a servo failed; ``servo_id`` and ``joint`` say which, if known."""

    def __init__(self, message: str, servo_id: int | None = None, joint: str | None = None):
        super().__init__(message)
        self.servo_id = servo_id
        self.joint = joint


class PortError(BusError):
    """The serial port could not be opened or used."""


class ServoNoReply(BusError):
    """A servo sent no status packet in time (unpowered, unplugged, wrong ID or baud rate)."""


class ServoCorruptReply(BusError):
    """A servo's status packet was corrupted (bad CRC, truncated, wrong length)."""


class ServoStatusError(BusError):
    """A servo answered with an error in its status packet."""

    def __init__(self, message: str, servo_id: int, joint: str | None, error: int):
        super().__init__(message, servo_id, joint)
        self.error = error


class HardwareAlert(ServoStatusError):
    """A servo raised its hardware-alert bit (overheating, overload, voltage, ...)."""


@dataclass(frozen=True)
class Motor:
    """One servo on the bus: its joint name, ID and expected model."""

    joint: str
    servo_id: int
    model: str


def koch_motors(arm: str) -> tuple[Motor, ...]:
    """The six servos of a Koch v1.1 ``arm`` ("follower" or "leader") in joint order."""
    return tuple(
        Motor(joint, SERVO_IDS[joint], model)
        for joint, model in zip(JOINT_NAMES, arm_models(arm), strict=True)
    )


class _PortHandler(sdk.PortHandler):
    """The SDK's port handler with the adapter's latency timer as a setting.

    The SDK waits ``2 * LATENCY_TIMER + 2`` ms (plus the bytes' time) for a status packet,
    with ``LATENCY_TIMER`` fixed at 16 ms (an FTDI adapter's default).
    """

    def __init__(self, port_name: str, latency_ms: float):
        super().__init__(port_name)
        self.latency_ms = float(latency_ms)

    def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def readPort(self, length):  # noqa: N802 - the SDK's name
        """The SDK's read, but one that finds no byte waits for one instead of returning.

        The SDK polls its non-blocking port in a loop until a packet's timeout; this read
        sleeps in ``select`` until a byte arrives or that timeout passes, so a process waiting
        for a reply leaves the CPU to whoever must send it (an emulator on the same machine)
        and wakes as soon as it comes. What is read, and when a read times out, are the SDK's.
        """
        data = self.ser.read(length)
        if data or length <= 0:
            return data
        remaining_ms = self.packet_timeout - self.getTimeSinceStart()
        if remaining_ms <= 0:
            return data
        try:
            ready, _, _ = select.select([self.ser.fileno()], [], [], remaining_ms / 1e3 + 1e-4)
        except (AttributeError, OSError, ValueError):  # no selectable port: the SDK's polling
            return data
        return self.ser.read(length) if ready else data


class MotorBus:
    """Register access to a set of servos on one serial port (1 Mbaud Protocol 2.0).

    ``latency_ms`` is the USB adapter's latency timer (the SDK's 16 ms by default); the
    reply timeout is about twice it. Raise it for an emulated bus on a busy machine.
    """

    def __init__(
        self,
        port: str,
        motors: Iterable[Motor] = (),
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        retries: int = 1,
        latency_ms: float = DEFAULT_LATENCY_MS,
    ):
        if not latency_ms > 0:
            raise ValueError(f"latency_ms must be positive, got {latency_ms}")
        if baudrate not in BAUD_RATE_VALUES.values():
            valid = ", ".join(str(b) for b in BAUD_RATE_VALUES.values())
            raise ValueError(f"baud rate {baudrate} is not a Dynamixel rate; valid: {valid}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.port = str(port)
        self.motors: tuple[Motor, ...] = tuple(motors)
        self.baudrate = int(baudrate)
        self.retries = int(retries)
        self.latency_ms = float(latency_ms)
        self._by_joint = {m.joint: m for m in self.motors}
        self._by_id = {m.servo_id: m for m in self.motors}
        self._lock = threading.RLock()
        self._port: sdk.PortHandler | None = None
        self._packets = sdk.PacketHandler(2.0)

    @classmethod
    def koch(cls, port: str, arm: str, **options) -> MotorBus:
        """A bus with the six servos of a Koch v1.1 ``arm``."""
        return cls(port, koch_motors(arm), **options)

    # -- lifecycle --
    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> MotorBus:
        with self._lock:
            if self._port is not None:
                return self
            handler = _PortHandler(self.port, self.latency_ms)
            try:
                opened = handler.openPort() and handler.setBaudRate(self.baudrate)
            except (OSError, serial.SerialException) as exc:
                raise PortError(
                    f"cannot open serial port {self.port!r}: {exc}; check the path "
                    "(e.g. /dev/ttyUSB0, or the pty printed by `jenkins hw emulate`) and permissions"
                ) from None
            if not opened:
                raise PortError(f"cannot set {self.port!r} to {self.baudrate} baud")
            self._port = handler
            return self

    def close(self) -> None:
        with self._lock:
            if self._port is not None:
                try:
                    self._port.ser.flush()  # the last packet (torque off) must leave first
                    self._port.closePort()
                except _SDK_FAILURES:
                    pass
                self._port = None

    def __enter__(self) -> MotorBus:
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- naming --
    def motor(self, servo: str | int) -> Motor:
        """The motor for a joint name or servo ID (IDs not in ``motors`` get a bare Motor)."""
        if isinstance(servo, str):
            if servo not in self._by_joint:
                raise KeyError(
                    f"unknown joint {servo!r} on this bus; joints: {', '.join(self._by_joint)}"
                )
            return self._by_joint[servo]
        if servo in self._by_id:
            return self._by_id[servo]
        return Motor(f"id {servo}", int(servo), "")

    @staticmethod
    def label(motor: Motor) -> str:
        if motor.joint.startswith("id "):
            return f"servo {motor.servo_id}"
        return f"servo {motor.servo_id} ({motor.joint})"

    # -- instructions --
    def ping(self, servo: str | int) -> int:
        """Model Number of one servo."""
        motor = self.motor(servo)

        def attempt():
            model, result, error = self._packets.ping(self._handler(), motor.servo_id)
            return model, result, error

        return self._transact(motor, "ping", attempt)

    def scan(self) -> dict[int, int]:
        """Model Number of every servo that answers a broadcast ping, by ID."""
        with self._lock:
            found: dict[int, int] = {}
            for _ in range(self.retries + 1):
                try:
                    replies, result = self._packets.broadcastPing(self._handler())
                except _SDK_FAILURES as exc:
                    self._release()
                    raise PortError(f"broadcast ping on {self.port} failed: {exc}") from None
                found.update({int(i): int(v[0]) for i, v in replies.items()})
                if result in (sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT):
                    break
            return dict(sorted(found.items()))

    def read(self, name: str, servo: str | int) -> int:
        """Value of register ``name`` of one servo (signed where the register is)."""
        reg, motor = register(name), self.motor(servo)

        def attempt():
            data, result, error = self._packets.readTxRx(
                self._handler(), motor.servo_id, reg.address, reg.size
            )
            if result == sdk.COMM_SUCCESS and len(data) != reg.size:
                return None, sdk.COMM_RX_CORRUPT, error
            return (reg.from_raw(data) if result == sdk.COMM_SUCCESS else None), result, error

        return self._transact(motor, f"read of {name}", attempt)

    def write(self, name: str, servo: str | int, value: int) -> None:
        """Write register ``name`` of one servo and wait for its status packet."""
        reg, motor = register(name), self.motor(servo)
        data = list(_encode(reg, value, motor))

        def attempt():
            result, error = self._packets.writeTxRx(
                self._handler(), motor.servo_id, reg.address, reg.size, data
            )
            return None, result, error

        self._transact(motor, f"write of {name}={value}", attempt)

    def reboot(self, servo: str | int) -> None:
        """Reboot one servo (clears a hardware alert; torque comes back off)."""
        motor = self.motor(servo)

        def attempt():
            result, error = self._packets.reboot(self._handler(), motor.servo_id)
            return None, result, error & ~ERR_ALERT_BIT

        self._transact(motor, "reboot", attempt)

    def sync_read(self, name: str, servos: Iterable[str | int] | None = None) -> dict[str, int]:
        """Register ``name`` of several servos (default: all) in one Sync Read, by joint."""
        (result,) = sync_read_together([(self, name, servos)])
        if isinstance(result, BusError):
            raise result
        return result

    def _sync_read_motors(self, servos: Iterable[str | int] | None) -> list[Motor]:
        return [self.motor(s) for s in servos] if servos is not None else list(self.motors)

    def _sync_read_retries(self, reg: Register, motors: list[Motor], first) -> dict[str, int]:
        """The replies of the Sync Read ``first`` sent (it raises what sending raised), then
        up to ``retries`` more whole tries; the lock is held."""
        last: BusError | None = None
        for attempt in range(self.retries + 1):
            try:
                if attempt == 0:
                    return self._sync_read_replies(reg, motors, first())
                return self._sync_read_replies(reg, motors, self._sync_read_send(reg, motors))
            except (ServoNoReply, ServoCorruptReply) as exc:
                last = exc
        assert last is not None
        raise type(last)(
            f"{last} (after {self.retries + 1} tries)", last.servo_id, last.joint
        ) from None

    def sync_write(self, name: str, values: Mapping[str | int, int]) -> None:
        """Write register ``name`` of several servos in one Sync Write (no reply)."""
        reg = register(name)
        with self._lock:
            group = sdk.GroupSyncWrite(self._handler(), self._packets, reg.address, reg.size)
            for servo, value in values.items():
                motor = self.motor(servo)
                group.addParam(motor.servo_id, list(_encode(reg, value, motor)))
            try:
                result = group.txPacket()
            except _SDK_FAILURES as exc:
                raise PortError(f"sync write of {name} on {self.port} failed: {exc}") from None
            finally:  # also on Ctrl-C mid-write, so closing can still turn torque off
                self._release()
            if result != sdk.COMM_SUCCESS:
                raise PortError(
                    f"sync write of {name} on {self.port} failed: "
                    f"{self._packets.getTxRxResult(result)}"
                )

    def check_models(self) -> None:
        """Ping every motor; raise naming the first that is missing or of the wrong model."""
        for motor in self.motors:
            found = self.ping(motor.joint)
            if motor.model and found != MODEL_NUMBERS[motor.model]:
                raise BusError(
                    f"{self.label(motor)} on {self.port} is a {model_name(found)} ({found}) but a "
                    f"{motor.model} ({MODEL_NUMBERS[motor.model]}) is expected there: is the right "
                    "arm on this port, and were the IDs set up in joint order?",
                    motor.servo_id,
                    motor.joint,
                )

    # -- internals --
    def _handler(self) -> sdk.PortHandler:
        if self._port is None:
            raise PortError(f"the bus on {self.port} is not open (call open() first)")
        return self._port

    def _release(self) -> None:
        # An exception inside the SDK leaves its busy flag set; every later call would fail.
        if self._port is not None:
            self._port.is_using = False

    def _sync_read_send(self, reg: Register, motors: list[Motor]):
        """Send one Sync Read instruction; what :meth:`_sync_read_replies` needs, or the
        error that sending raised (the replies' turn raises it, so retries see it there)."""
        # GroupSyncRead discards each status packet's error byte, so the replies are read
        # with the SDK's readRx to keep the hardware-alert bit.
        group = sdk.GroupSyncRead(self._handler(), self._packets, reg.address, reg.size)
        for motor in motors:
            group.addParam(motor.servo_id)
        try:
            result = group.txPacket()
        except _SDK_FAILURES as exc:
            self._release()
            return ServoCorruptReply(
                f"sync read of {reg.name} on {self.port}: unreadable reply ({exc!r})"
            )
        if result != sdk.COMM_SUCCESS:
            self._release()
            return PortError(
                f"sync read of {reg.name} on {self.port} failed: "
                f"{self._packets.getTxRxResult(result)}"
            )
        return group

    def _sync_read_replies(self, reg: Register, motors: list[Motor], sent) -> dict[str, int]:
        """Every servo's status packet for the Sync Read ``sent`` (or raise what it failed with)."""
        if isinstance(sent, BaseException):
            raise sent
        try:
            values = {}
            for motor in motors:
                data, result, error = self._packets.readRx(
                    self._handler(), motor.servo_id, reg.size
                )
                if result == sdk.COMM_SUCCESS and len(data) != reg.size:
                    result = sdk.COMM_RX_CORRUPT
                self._check(motor, f"sync read of {reg.name}", result, error)
                values[motor.joint] = reg.from_raw(data)
            return values
        except _SDK_FAILURES as exc:
            raise ServoCorruptReply(
                f"sync read of {reg.name} on {self.port}: unreadable reply ({exc!r})"
            ) from None
        finally:
            self._release()

    def _transact(self, motor: Motor, what: str, attempt):
        with self._lock:
            for tries in range(1, self.retries + 2):
                try:
                    value, result, error = attempt()
                except _SDK_FAILURES as exc:
                    value, result, error = None, sdk.COMM_RX_CORRUPT, 0
                    if isinstance(exc, (OSError, serial.SerialException)):
                        self._release()
                        raise PortError(f"{what} on {self.port} failed: {exc}") from None
                finally:
                    self._release()
                retry = result in _RETRIABLE or (
                    result == sdk.COMM_SUCCESS and error & 0x7F == ERR_CRC
                )
                if retry and tries <= self.retries:
                    continue
                self._check(motor, what, result, error, tries)
                return value

    def _check(self, motor: Motor, what: str, result: int, error: int, tries: int = 1) -> None:
        label = self.label(motor)
        suffix = f" (after {tries} tries)" if tries > 1 else ""
        if result == sdk.COMM_RX_TIMEOUT:
            raise ServoNoReply(
                f"{label} did not answer the {what} on {self.port}{suffix}: check its power, "
                f"cable and ID, and that the bus runs at {self.baudrate} baud",
                motor.servo_id,
                motor.joint,
            )
        if result in (sdk.COMM_RX_CORRUPT, sdk.COMM_RX_FAIL):
            raise ServoCorruptReply(
                f"{label} sent a corrupted status packet for the {what} on {self.port}{suffix} "
                "(bad CRC or truncated): check the cable and the bus's power supply",
                motor.servo_id,
                motor.joint,
            )
        if result != sdk.COMM_SUCCESS:
            raise PortError(
                f"{what} of {label} on {self.port} failed: {self._packets.getTxRxResult(result)}",
                motor.servo_id,
                motor.joint,
            )
        if error & ERR_ALERT_BIT:
            raise HardwareAlert(
                f"{label} raised its hardware alert during the {what}: "
                f"{self._hardware_error(motor)}; remove the cause, then reboot the servo",
                motor.servo_id,
                motor.joint,
                error,
            )
        if error:
            raise ServoStatusError(
                f"{label} rejected the {what}: {describe_error(error)}",
                motor.servo_id,
                motor.joint,
                error,
            )

    def _hardware_error(self, motor: Motor) -> str:
        reg = register("hardware_error_status")
        try:
            data, result, _ = self._packets.readTxRx(
                self._handler(), motor.servo_id, reg.address, reg.size
            )
        except _SDK_FAILURES:
            result, data = sdk.COMM_RX_CORRUPT, []
        finally:
            self._release()
        if result != sdk.COMM_SUCCESS or len(data) != 1:
            return "Hardware Error Status unreadable"
        bits = [name for bit, name in HARDWARE_ERROR_BITS.items() if data[0] & (1 << bit)]
        return "Hardware Error Status: " + (", ".join(bits) or f"0x{data[0]:02x}")


def sync_read_together(
    reads: Sequence[tuple[MotorBus, str, Iterable[str | int] | None]],
) -> list[dict[str, int] | BusError]:
    """One Sync Read on each of several buses, ``(bus, register, servos or None)``, at once.

    Every instruction goes out before any reply is awaited, so the buses' round trips
    overlap (two arms on two adapters wait for one USB latency, not two); then each bus's
    replies are read in turn, with its own retries (as :meth:`MotorBus.sync_read`). Each
    bus is locked from its instruction to its last reply. Per read: the values by joint,
    or the :class:`BusError` it failed with (returned, so that the caller knows whose).
    """
    with contextlib.ExitStack() as locks:
        started = []
        try:
            for bus, name, servos in reads:
                reg, motors = register(name), bus._sync_read_motors(servos)
                locks.enter_context(bus._lock)
                started.append((bus, reg, motors, bus._sync_read_send(reg, motors)))
        except BaseException:
            for bus, *_ in started:
                bus._release()
            raise
        results: list[dict[str, int] | BusError] = []
        for bus, reg, motors, sent in started:
            try:
                results.append(bus._sync_read_retries(reg, motors, lambda sent=sent: sent))
            except BusError as exc:  # the other buses' replies are still read
                results.append(exc)
        return results


def _encode(reg: Register, value: int, motor: Motor) -> bytes:
    if not reg.writable:
        raise ValueError(f"register {reg.name} is read-only")
    try:
        return reg.to_raw(int(value))
    except OverflowError:
        raise ValueError(
            f"{reg.name}={value} does not fit in {reg.size} byte(s) for servo {motor.servo_id}"
        ) from None
