"""The wire under the servo bus: one serial port, its transactions and their errors.

:class:`ServoPort` opens the port through the real ``dynamixel_sdk`` (Protocol 2.0), holds
the lock every call takes (so a watchdog thread may share it), runs one instruction with its
retries (:meth:`ServoPort._transact`) and turns the SDK's result and error codes into the
exceptions below, which name the servo, the joint and the Dynamixel error.
:class:`jenkins_env.hw.bus.MotorBus` builds the register API on it.
"""

from __future__ import annotations

import select
import threading
from dataclasses import dataclass

import dynamixel_sdk as sdk
import serial

from jenkins_env.errors import JenkinsError

from .control_table import BAUD_RATE_VALUES, DEFAULT_BAUDRATE, register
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
SDK_FAILURES = (OSError, serial.SerialException, IndexError, ValueError, TypeError)
"""What the SDK raises when a port or a packet is unusable."""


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


class _PortHandler(sdk.PortHandler):
    """The SDK's port handler with the adapter's latency timer as a setting, and reads that wait.

    The SDK waits ``2 * LATENCY_TIMER + 2`` ms (plus the bytes' time) for a status packet,
    with ``LATENCY_TIMER`` fixed at 16 ms (an FTDI adapter's default). It reads by polling
    its non-blocking port, a few bytes a call; here one call takes whatever has arrived and
    hands it out as asked, and a read that finds nothing sleeps in ``select`` until a byte
    comes or the packet's timeout passes, so a process waiting for a reply leaves the CPU
    to whoever must send it (an emulator on the same machine) and wakes as soon as it
    comes. What is read, and when a read times out, are the SDK's.
    """

    READ_CHUNK = 4096

    def __init__(self, port_name: str, latency_ms: float):
        super().__init__(port_name)
        self.latency_ms = float(latency_ms)
        self._unread = bytearray()

    def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def clearPort(self):  # noqa: N802 - the SDK's name
        self._unread.clear()
        super().clearPort()

    def closePort(self):  # noqa: N802 - the SDK's name
        self._unread.clear()
        super().closePort()

    def getBytesAvailable(self):  # noqa: N802 - the SDK's name
        return len(self._unread) + super().getBytesAvailable()

    def readPort(self, length):  # noqa: N802 - the SDK's name
        if length <= 0:
            return b""
        if not self._unread:
            self._unread += self._arrived()
        data = bytes(self._unread[:length])
        del self._unread[:length]
        return data

    def _arrived(self) -> bytes:
        """What has arrived; when nothing has, what arrives first before the packet's timeout."""
        data = self.ser.read(self.READ_CHUNK)
        if data:
            return data
        remaining_ms = self.packet_timeout - self.getTimeSinceStart()
        if remaining_ms <= 0:
            return data
        try:
            ready, _, _ = select.select([self.ser.fileno()], [], [], remaining_ms / 1e3 + 1e-4)
        except (AttributeError, OSError, ValueError):  # no selectable port: the SDK's polling
            return data
        return self.ser.read(self.READ_CHUNK) if ready else data


class ServoPort:
    """One serial port of servos (1 Mbaud Protocol 2.0): open, close, transactions, errors.

    ``latency_ms`` is the USB adapter's latency timer (the SDK's 16 ms by default); the
    reply timeout is about twice it. Raise it for an emulated bus on a busy machine.
    """

    def __init__(
        self,
        port: str,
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
        self.baudrate = int(baudrate)
        self.retries = int(retries)
        self.latency_ms = float(latency_ms)
        self._lock = threading.RLock()
        self._port: sdk.PortHandler | None = None
        self._packets = sdk.PacketHandler(2.0)

    # -- lifecycle --
    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> ServoPort:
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
                except SDK_FAILURES:
                    pass
                self._port = None

    def __enter__(self) -> ServoPort:
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    @staticmethod
    def label(motor: Motor) -> str:
        if motor.joint.startswith("id "):
            return f"servo {motor.servo_id}"
        return f"servo {motor.servo_id} ({motor.joint})"

    # -- transactions --
    def _handler(self) -> sdk.PortHandler:
        if self._port is None:
            raise PortError(f"the bus on {self.port} is not open (call open() first)")
        return self._port

    def _release(self) -> None:
        # An exception inside the SDK leaves its busy flag set; every later call would fail.
        if self._port is not None:
            self._port.is_using = False

    def _transact(self, motor: Motor, what: str, attempt):
        with self._lock:
            for tries in range(1, self.retries + 2):
                try:
                    value, result, error = attempt()
                except SDK_FAILURES as exc:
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
        except SDK_FAILURES:
            result, data = sdk.COMM_RX_CORRUPT, []
        finally:
            self._release()
        if result != sdk.COMM_SUCCESS or len(data) != 1:
            return "Hardware Error Status unreadable"
        bits = [name for bit, name in HARDWARE_ERROR_BITS.items() if data[0] & (1 << bit)]
        return "Hardware Error Status: " + (", ".join(bits) or f"0x{data[0]:02x}")
