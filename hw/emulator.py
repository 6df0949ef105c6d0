"""A Dynamixel bus emulator on a pseudo-terminal: Protocol 2.0 byte for byte, with faults.

``BusEmulator`` runs a thread that owns the master side of a pty; give its ``port`` (the
slave path) to ``dynamixel_sdk.PortHandler`` like a USB adapter. It serves a set of
:class:`jenkins_env.hw.emulated_servo.EmulatedServo` (a control table, a position that moves
toward the goal or along a scripted motion) and answers ping, read, write, sync read, sync
write, bulk read and reboot. It only
understands the client when the pty's baud rate matches its Baud Rate register, like a real
bus. Faults: ``drop_replies`` (no reply), ``corrupt_replies`` (bad CRC), ``truncate_replies``,
``mangle_replies`` (any rewrite of the reply bytes), ``hardware_alert`` (error bit 0x80),
``vanish`` (the servo disappears mid-run) and ``delay_replies`` (late replies).

``serve_koch`` (``jenkins hw emulate``) runs the Koch arms' buses standalone.
"""

from __future__ import annotations

import math
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Callable, Iterable

from jenkins_env.constants import JOINT_NAMES

from . import protocol as p
from .control_table import BAUD_RATE_VALUES, DEFAULT_BAUDRATE, SERVO_IDS, arm_models
from .emulated_servo import OVERHEATING, EmulatedServo, Mangle, Motion, drop, flip_crc, halve

__all__ = ["BusEmulator", "EmulatedServo", "serve_koch", "sine_motion"]

INTER_BYTE_TIMEOUT_S = 0.05
"""A partial packet older than this is dropped, like a servo's receive timeout."""


class BusEmulator:
    """A thread serving a set of ``EmulatedServo`` on a pseudo-terminal (``self.port``).

    Use as a context manager, or ``start()`` / ``stop()``; ``stop()`` joins the thread with a
    timeout and closes the pty, so a test never leaves it running.
    """

    def __init__(self, servos: Iterable[EmulatedServo]):
        self.servos: dict[int, EmulatedServo] = {}
        for servo in servos:
            if servo.servo_id in self.servos:
                raise ValueError(f"two emulated servos share ID {servo.servo_id}")
            self.servos[servo.servo_id] = servo
        self.lock = threading.RLock()
        self.packets_received = 0
        self.corrupt_received = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self.port = ""
        self._t0 = time.monotonic()

    @classmethod
    def koch(cls, arm: str, positions: Iterable[float] | None = None) -> BusEmulator:
        """The six servos of a Koch v1.1 ``arm`` ("follower" or "leader"), IDs 1..6."""
        models = arm_models(arm)
        positions = list(positions) if positions is not None else [2047.0] * len(models)
        return cls(
            EmulatedServo(SERVO_IDS[name], model, pos)
            for name, model, pos in zip(JOINT_NAMES, models, positions, strict=True)
        )

    # -- lifecycle --
    def start(self) -> str:
        """Open the pty and start serving; return the port path for ``PortHandler``."""
        if self._thread is not None:
            return self.port
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._t0 = time.monotonic()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="dynamixel-emulator", daemon=True)
        self._thread.start()
        return self.port

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (joined within ``timeout_s``) and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                raise RuntimeError("the bus emulator thread did not stop within its timeout")
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> BusEmulator:
        self.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.stop()

    # -- inspection and scripting --
    def servo(self, servo_id: int) -> EmulatedServo:
        try:
            return self.servos[servo_id]
        except KeyError:
            raise KeyError(
                f"no emulated servo with ID {servo_id}; IDs: {sorted(self.servos)}"
            ) from None

    def elapsed(self) -> float:
        """Seconds since ``start()``, the time axis of scripted motions."""
        return time.monotonic() - self._t0

    def torque(self) -> dict[int, int]:
        """Torque Enable of every servo, by ID."""
        with self.lock:
            return {i: s.get("torque_enable") for i, s in self.servos.items()}

    def set_motion(self, servo_id: int, motion: Motion | None) -> None:
        """Script a servo's encoder position (a person moving the arm); ``None`` releases it."""
        with self.lock:
            self.servo(servo_id).motion = motion

    # -- fault injection --
    def mangle_replies(self, servo_id: int, mangle: Mangle, count: int = 1) -> None:
        """Pass the servo's next ``count`` replies through ``mangle`` before sending them."""
        with self.lock:
            self.servo(servo_id).faults.mangles.extend([mangle] * count)

    def drop_replies(self, servo_id: int, count: int = 1) -> None:
        self.mangle_replies(servo_id, drop, count)

    def corrupt_replies(self, servo_id: int, count: int = 1) -> None:
        self.mangle_replies(servo_id, flip_crc, count)

    def truncate_replies(self, servo_id: int, count: int = 1) -> None:
        self.mangle_replies(servo_id, halve, count)

    def delay_replies(self, servo_id: int, delay_s: float, count: int = 1) -> None:
        with self.lock:
            faults = self.servo(servo_id).faults
            faults.reply_delay_s, faults.delayed_replies = float(delay_s), count

    def hardware_alert(self, servo_id: int, status: int = OVERHEATING) -> None:
        """Raise the alert bit in every reply and set Hardware Error Status (until reboot)."""
        with self.lock:
            servo = self.servo(servo_id)
            servo.faults.alert = True
            servo.set("hardware_error_status", status)

    def vanish(self, servo_id: int, after_s: float = 0.0) -> None:
        """The servo stops answering (and obeying) ``after_s`` seconds from now."""
        with self.lock:
            self.servo(servo_id).faults.vanish_at = time.monotonic() + after_s

    # -- serving --
    def _serve(self) -> None:
        reader = p.PacketReader()
        last_rx = time.monotonic()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.02)
                if not ready:
                    if reader.pending and time.monotonic() - last_rx > INTER_BYTE_TIMEOUT_S:
                        reader.clear()
                    continue
                data = os.read(self._master, 4096)
            except OSError:
                if self._stop.wait(0.01):
                    return
                continue
            last_rx = time.monotonic()
            if not self._client_baud_matches():
                continue
            for packet in reader.feed(data):
                self.packets_received += 1
                self._handle(packet)

    def _client_baud_matches(self) -> bool:
        try:
            speed = termios.tcgetattr(self._slave)[4]
        except termios.error:
            return True
        any_servo = next(iter(self.servos.values()), None)
        if any_servo is None:
            return True
        baud = BAUD_RATE_VALUES.get(any_servo.get("baud_rate"), DEFAULT_BAUDRATE)
        return speed == getattr(termios, f"B{baud}", speed)

    def _alive(self, now: float) -> list[EmulatedServo]:
        return [
            s
            for s in self.servos.values()
            if s.faults.vanish_at is None or now < s.faults.vanish_at
        ]

    def _handle(self, packet: p.Packet) -> None:
        now = time.monotonic()
        with self.lock:
            alive = {s.servo_id: s for s in self._alive(now)}
            for servo in alive.values():
                servo.advance(now, self._t0)
            replies = self._respond(packet, alive)
        for servo, error, data in replies:
            self._reply(servo, error, data)

    def _respond(self, packet: p.Packet, alive: dict[int, EmulatedServo]):
        """The (servo, error, data) status replies to ``packet``, in bus order."""
        target = packet.servo_id
        broadcast = target == p.BROADCAST_ID
        if not packet.crc_ok:
            self.corrupt_received += 1
            return [] if broadcast or target not in alive else [(alive[target], p.ERR_CRC, b"")]
        inst, params = packet.instruction, packet.params
        if inst in (p.INST_SYNC_READ, p.INST_SYNC_WRITE, p.INST_BULK_READ):
            return self._respond_group(inst, params, alive) if broadcast else []
        if inst == p.INST_PING:
            servos = sorted(alive.values(), key=lambda s: s.servo_id) if broadcast else []
            if not broadcast and target in alive:
                servos = [alive[target]]
            return [(s, 0, bytes(s.table[0:2]) + bytes(s.table[6:7])) for s in servos]
        servos = list(alive.values()) if broadcast else [alive[target]] if target in alive else []
        replies = []
        for servo in servos:
            if inst == p.INST_READ:
                if len(params) != 4:
                    replies.append((servo, p.ERR_DATA_LENGTH, b""))
                    continue
                error, data = servo.read(_word(params, 0), _word(params, 2))
                replies.append((servo, error, data))
            elif inst == p.INST_WRITE:
                error = (
                    p.ERR_DATA_LENGTH
                    if len(params) < 3
                    else servo.write(_word(params, 0), params[2:])
                )
                replies.append((servo, error, b""))
            elif inst == p.INST_REBOOT:
                servo.reboot()
                replies.append((servo, 0, b""))
            else:
                replies.append((servo, p.ERR_INSTRUCTION, b""))
        return [] if broadcast else replies

    def _respond_group(self, inst: int, params: bytes, alive: dict[int, EmulatedServo]):
        replies = []
        if inst == p.INST_BULK_READ:
            for i in range(0, len(params) - 4, 5):
                servo = alive.get(params[i])
                if servo is not None:
                    replies.append((servo, *servo.read(_word(params, i + 1), _word(params, i + 3))))
            return replies
        if len(params) < 4:
            return []
        address, length = _word(params, 0), _word(params, 2)
        if inst == p.INST_SYNC_READ:
            for servo_id in params[4:]:
                if servo_id in alive:
                    replies.append((alive[servo_id], *alive[servo_id].read(address, length)))
            return replies
        stride = 1 + length
        for i in range(4, len(params) - stride + 1, stride):
            servo = alive.get(params[i])
            if servo is not None:
                servo.write(address, params[i + 1 : i + stride])
        return []

    def _reply(self, servo: EmulatedServo, error: int, data: bytes) -> None:
        faults = servo.faults
        with self.lock:
            if faults.alert:
                error |= p.ERR_ALERT_BIT
            packet = p.build_status(servo.servo_id, error, data)
            if faults.mangles:
                packet = faults.mangles.popleft()(packet)
            delay = servo.get("return_delay_time") * 2e-6
            if faults.delayed_replies > 0:
                faults.delayed_replies -= 1
                delay += faults.reply_delay_s
        if not packet:
            return
        if delay > 0 and self._stop.wait(delay):
            return
        try:
            os.write(self._master, bytes(packet))
        except OSError:
            pass


def _word(data: bytes, offset: int) -> int:
    return int.from_bytes(data[offset : offset + 2], "little")


def sine_motion(center_ticks: float, amplitude_ticks: float, period_s: float, phase: float = 0.0):
    """A scripted motion ``center + amplitude * sin(2 pi t / period + phase)`` in ticks."""

    def motion(t: float) -> float:
        return center_ticks + amplitude_ticks * math.sin(2.0 * math.pi * t / period_s + phase)

    return motion


def serve_koch(
    arms: Iterable[str],
    *,
    seconds: float | None = None,
    sweep_s: float = 0.0,
    move_leader: bool = False,
    on_ready: Callable[[dict[str, str]], None] | None = None,
) -> dict:
    """Emulate each Koch ``arm``'s bus until ``seconds`` pass (None: until Ctrl-C).

    For the first ``sweep_s`` seconds every joint sweeps through its range (a person
    calibrating); then, with ``move_leader``, the leader keeps moving slowly (a person
    teleoperating). ``on_ready(ports)`` runs once the ports are open; from then on Ctrl-C
    (SIGINT) stops cleanly, however soon it comes. Returns the ports, the packets each bus
    received and every servo's torque at exit.
    """
    emulators = {arm: BusEmulator.koch(arm) for arm in arms}
    ports = {arm: emulator.start() for arm, emulator in emulators.items()}
    timer = None
    if sweep_s > 0:
        for emulator in emulators.values():
            _script(emulator, amplitude_ticks=600.0, period_s=1.0)
        timer = threading.Timer(sweep_s, _after_sweep, (emulators, move_leader))
        timer.daemon = True
        timer.start()
    else:
        _after_sweep(emulators, move_leader)
    try:
        if on_ready is not None:
            on_ready(ports)
        deadline = None if seconds is None else time.monotonic() + seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        if timer is not None:
            timer.cancel()
        for emulator in emulators.values():
            emulator.stop()
    return {
        "ports": ports,
        "packets_received": {arm: e.packets_received for arm, e in emulators.items()},
        "torque_at_exit": {arm: e.torque() for arm, e in emulators.items()},
    }


def _script(emulator: BusEmulator, amplitude_ticks: float, period_s: float) -> None:
    """Sine motions about each servo's present encoder position, one period per joint."""
    for i, servo in enumerate(emulator.servos.values()):
        motion = sine_motion(servo.actual, amplitude_ticks, period_s * (1 + 0.3 * i), phase=i)
        emulator.set_motion(servo.servo_id, motion)


def _after_sweep(emulators: dict[str, BusEmulator], move_leader: bool) -> None:
    for arm, emulator in emulators.items():
        for servo_id in emulator.servos:
            emulator.set_motion(servo_id, None)
        if arm == "leader" and move_leader:
            _script(emulator, amplitude_ticks=250.0, period_s=3.0)
