"""The servo bus: registers and ticks over the real ``dynamixel_sdk`` (Protocol 2.0).

``MotorBus`` names servos by joint (or ID) and registers by name
(:mod:`jenkins_env.hw.control_table`), on a :class:`jenkins_env.hw.port.ServoPort`, which
turns the SDK's result and error codes into exceptions that name the servo, the joint and
the Dynamixel error. It knows nothing of radians; :mod:`jenkins_env.hw.follower` does the
conversion.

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

import atexit
import contextlib
from collections.abc import Iterable, Mapping, Sequence

import dynamixel_sdk as sdk

from jenkins_env.constants import JOINT_NAMES

from .control_table import (
    DEFAULT_BAUDRATE,
    MODEL_NUMBERS,
    SERVO_IDS,
    Register,
    arm_models,
    model_name,
    register,
)
from .port import (
    DEFAULT_LATENCY_MS,
    HARDWARE_ERROR_BITS,
    SDK_FAILURES,
    BusError,
    HardwareAlert,
    Motor,
    PortError,
    ServoCorruptReply,
    ServoNoReply,
    ServoPort,
    ServoStatusError,
)
from .protocol import ERR_ALERT_BIT

__all__ = [
    "ArmOnBus",
    "DEFAULT_LATENCY_MS",
    "HARDWARE_ERROR_BITS",
    "BusError",
    "HardwareAlert",
    "Motor",
    "MotorBus",
    "PortError",
    "ServoCorruptReply",
    "ServoNoReply",
    "ServoStatusError",
    "koch_motors",
    "sync_read_together",
]


def koch_motors(arm: str) -> tuple[Motor, ...]:
    """The six servos of a Koch v1.1 ``arm`` ("follower" or "leader") in joint order."""
    return tuple(
        Motor(joint, SERVO_IDS[joint], model)
        for joint, model in zip(JOINT_NAMES, arm_models(arm), strict=True)
    )


class MotorBus(ServoPort):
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
        super().__init__(port, baudrate=baudrate, retries=retries, latency_ms=latency_ms)
        self.motors: tuple[Motor, ...] = tuple(motors)
        self._by_joint = {m.joint: m for m in self.motors}
        self._by_id = {m.servo_id: m for m in self.motors}

    @classmethod
    def koch(cls, port: str, arm: str, **options) -> MotorBus:
        """A bus with the six servos of a Koch v1.1 ``arm``."""
        return cls(port, koch_motors(arm), **options)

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
                except SDK_FAILURES as exc:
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

    def _sync_read_retries(self, reg: Register, motors: list[Motor], sent) -> dict[str, int]:
        """The replies of the Sync Read already ``sent`` (:meth:`_sync_read_send`), then up
        to ``retries`` more whole tries; the lock is held."""
        last: BusError | None = None
        for attempt in range(self.retries + 1):
            if attempt:
                sent = self._sync_read_send(reg, motors)
            try:
                return self._sync_read_replies(reg, motors, sent)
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
            except SDK_FAILURES as exc:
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

    # -- sync read internals --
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
        except SDK_FAILURES as exc:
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
        except SDK_FAILURES as exc:
            raise ServoCorruptReply(
                f"sync read of {reg.name} on {self.port}: unreadable reply ({exc!r})"
            ) from None
        finally:
            self._release()


class ArmOnBus:
    """An arm on a Koch bus of its own: connected once, closed once (also at interpreter exit)."""

    bus: MotorBus
    _closed = False

    def _connect(self, port: str, arm: str, setup, **bus_options) -> None:
        """Open ``arm``'s bus on ``port`` as ``self.bus`` and run ``setup()``; close on failure.

        :meth:`close` is registered to run at exit, so the arm is released however the
        process ends; when ``setup`` raises, the arm closes and the error propagates.
        """
        self.bus = MotorBus.koch(port, arm, **bus_options)
        self.bus.open()
        atexit.register(self.close)
        try:
            setup()
        except BaseException:
            self.close()
            raise

    def _before_close(self) -> None:
        """What the arm does on the open bus before it closes (nothing by default)."""

    def close(self) -> None:
        """Release the arm and close its port (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self._before_close()
        self.bus.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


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
                results.append(bus._sync_read_retries(reg, motors, sent))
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
