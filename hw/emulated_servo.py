"""One emulated Dynamixel servo: its control table, its motion, and the faults in its replies.

An ``EmulatedServo`` holds a control table (EEPROM writable only with torque off) and moves
its present position toward the goal at the model's speed limit, or along a scripted
``Motion`` (a person moving the leader). Its ``read``/``write`` apply a servo's checks;
:class:`jenkins_env.hw.emulator.BusEmulator` puts servos on a pseudo-terminal.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from . import protocol as p
from .control_table import (
    CONTROL_TABLE_SIZE,
    EEPROM_END,
    MAX_SPEED_RPM,
    MODEL_NUMBERS,
    POSITION_MODE,
    REGISTERS,
    TICKS_PER_REV,
    register,
)

OVERHEATING = 0x04
"""Hardware Error Status bit 2: overheating."""

_WRITABLE = bytearray(CONTROL_TABLE_SIZE)
_READABLE = bytearray(CONTROL_TABLE_SIZE)
for _reg in REGISTERS.values():
    for _addr in range(_reg.address, _reg.address + _reg.size):
        _READABLE[_addr] = 1
        _WRITABLE[_addr] = int(_reg.writable)

Motion = Callable[[float], float]
"""Scripted position: seconds since the emulator started -> encoder ticks (before homing)."""


Mangle = Callable[[bytes], bytes]
"""A fault applied to one outgoing status packet: bytes in, bytes on the wire out."""


@dataclass
class Faults:
    """Faults injected into one servo's replies."""

    mangles: deque[Mangle] = field(default_factory=deque)
    reply_delay_s: float = 0.0
    delayed_replies: int = 0
    alert: bool = False
    vanish_at: float | None = None


def drop(packet: bytes) -> bytes:
    """No reply at all."""
    return b""


def flip_crc(packet: bytes) -> bytes:
    """The packet with a wrong CRC."""
    return packet[:-1] + bytes([packet[-1] ^ 0xFF])


def halve(packet: bytes) -> bytes:
    """The first half of the packet (a truncated reply)."""
    return packet[: len(packet) // 2]


class EmulatedServo:
    """One servo: a control table, an encoder position and the faults injected into it."""

    def __init__(self, servo_id: int, model: str, position_ticks: float = 2047.0):
        if model not in MODEL_NUMBERS:
            raise ValueError(f"unknown servo model {model!r}; valid: {', '.join(MODEL_NUMBERS)}")
        self.servo_id = int(servo_id)
        self.model = model
        self.table = bytearray(CONTROL_TABLE_SIZE)
        self.actual = float(position_ticks)
        self.motion: Motion | None = None
        self.faults = Faults()
        self._last_update: float | None = None
        self._factory_defaults()

    def _factory_defaults(self) -> None:
        defaults = {
            "model_number": MODEL_NUMBERS[self.model],
            "firmware_version": 52,
            "id": self.servo_id,
            "baud_rate": 3,
            "return_delay_time": 0,
            "operating_mode": POSITION_MODE,
            "protocol_type": 2,
            "moving_threshold": 10,
            "temperature_limit": 70,
            "max_voltage_limit": 70,
            "min_voltage_limit": 35,
            "pwm_limit": 885,
            "current_limit": 1750,
            "velocity_limit": 445,
            "max_position_limit": TICKS_PER_REV - 1,
            "min_position_limit": 0,
            "shutdown": 0x34,
            "status_return_level": 2,
            "position_p_gain": 800,
            "present_input_voltage": 50,
            "present_temperature": 30,
        }
        for name, value in defaults.items():
            self.set(name, value)
        self.set("present_position", round(self.actual))
        self.set("goal_position", round(self.actual))

    # -- direct register access (tests and the emulator itself; no protocol checks) --
    def get(self, name: str) -> int:
        reg = register(name)
        return reg.from_raw(self.table[reg.address : reg.address + reg.size])

    def set(self, name: str, value: int) -> None:
        reg = register(name)
        self.table[reg.address : reg.address + reg.size] = reg.to_raw(value)

    @property
    def torque_enabled(self) -> bool:
        return bool(self.get("torque_enable"))

    def place(self, present_ticks: float) -> None:
        """Move the horn by hand so that Present Position reads ``present_ticks``."""
        self.actual = float(present_ticks) - self.get("homing_offset")
        self.set("present_position", round(present_ticks))

    # -- physics --
    def advance(self, now: float, t0: float) -> None:
        """Move the encoder position from the last update to ``now`` (monotonic seconds)."""
        dt = 0.0 if self._last_update is None else max(0.0, now - self._last_update)
        self._last_update = now
        before = self.actual
        target = None
        if self.motion is not None:
            self.actual = float(self.motion(now - t0))
        elif self.torque_enabled:
            target = self.get("goal_position") - self.get("homing_offset")
            speed = MAX_SPEED_RPM[self.model] / 60.0 * TICKS_PER_REV
            profile = self.get("profile_velocity")
            if profile:
                speed = min(speed, profile * 0.229 / 60.0 * TICKS_PER_REV)
            step = speed * dt
            self.actual += max(-step, min(step, target - self.actual))
        self.set("present_position", round(self.actual + self.get("homing_offset")))
        rpm = 0.0 if dt == 0 else (self.actual - before) / dt / TICKS_PER_REV * 60.0
        self.set("present_velocity", round(rpm / 0.229))
        moving = target is not None and abs(target - self.actual) > self.get("moving_threshold")
        self.set("moving", int(moving))

    # -- protocol-level access (with the servo's checks) --
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error, data) for a Read of ``length`` bytes at ``address``."""
        if length <= 0 or address < 0 or address + length > CONTROL_TABLE_SIZE:
            return p.ERR_ACCESS, b""
        if not all(_READABLE[address : address + length]):
            return p.ERR_ACCESS, b""
        return 0, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Error byte of a Write of ``data`` at ``address`` (0 when it was applied)."""
        end = address + len(data)
        if not data or address < 0 or end > CONTROL_TABLE_SIZE:
            return p.ERR_ACCESS
        if not all(_WRITABLE[address:end]):
            return p.ERR_ACCESS
        torque = REGISTERS["torque_enable"]
        torque_after = data[torque.address - address] if address <= torque.address < end else None
        if address < EEPROM_END and self.torque_enabled:
            return p.ERR_ACCESS
        goal = REGISTERS["goal_position"]
        if address <= goal.address and goal.address + goal.size <= end:
            value = goal.from_raw(data[goal.address - address : goal.address - address + goal.size])
            if self.get("operating_mode") == POSITION_MODE and not (
                self.get("min_position_limit") <= value <= self.get("max_position_limit")
            ):
                return p.ERR_DATA_LIMIT
        if torque_after is not None and torque_after > 1:
            return p.ERR_DATA_RANGE
        self.table[address:end] = data
        return 0

    def reboot(self) -> None:
        """Clear the RAM area as a power cycle would: torque off, no hardware error."""
        self.set("torque_enable", 0)
        self.set("hardware_error_status", 0)
        self.faults.alert = False
        self.set("goal_position", self.get("present_position"))
