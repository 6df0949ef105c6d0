"""MotorBus over the real dynamixel-sdk against the bus emulator on a pty, faults included."""

import random
import threading
import time

import pytest

from jenkins_env.commands.hw_scan import main as scan_main
from jenkins_env.hw import protocol as p
from jenkins_env.hw.bus import (
    BusError,
    HardwareAlert,
    MotorBus,
    PortError,
    ServoCorruptReply,
    ServoNoReply,
    ServoStatusError,
)
from jenkins_env.hw.emulator import BusEmulator

LATENCY_MS = 100
"""Generous reply timeouts (~0.2 s): the emulator thread may wait for a busy CPU."""


@pytest.fixture
def emulator():
    with BusEmulator.koch("follower", positions=[1000, 1500, 2000, 2500, 3000, 3500]) as emu:
        yield emu


@pytest.fixture
def bus(emulator):
    with MotorBus.koch(emulator.port, "follower", retries=1, latency_ms=LATENCY_MS) as bus:
        yield bus


def test_scan_finds_six_servos_with_their_models(emulator, capsys):
    assert scan_main(["--port", emulator.port, "--json"], "jenkins hw scan") == 0
    import json

    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [(s["id"], s["model_number"]) for s in result["servos"]] == [
        (1, 1060), (2, 1060), (3, 1200), (4, 1200), (5, 1200), (6, 1200)
    ]  # fmt: skip
    assert result["servos"][0]["model"] == "XL430-W250" and result["koch_arm"] == "follower"


def test_scan_at_the_wrong_baud_rate_finds_nothing(emulator, capsys):
    assert scan_main(["--port", emulator.port, "--baud", "57600", "--json"], "scan") == 1
    assert "no servo answered" in capsys.readouterr().out


def test_registers_and_sync_read_write(emulator, bus):
    bus.check_models()
    assert bus.ping("elbow_flex") == 1200
    assert bus.sync_read("present_position") == {
        "shoulder_pan": 1000, "shoulder_lift": 1500, "elbow_flex": 2000,
        "wrist_flex": 2500, "wrist_roll": 3000, "gripper": 3500,
    }  # fmt: skip
    bus.write("homing_offset", "gripper", -1500)  # signed 4-byte register
    assert bus.read("homing_offset", 6) == -1500
    assert bus.read("present_position", "gripper") == 2000
    bus.write("operating_mode", "elbow_flex", 4)
    bus.write("torque_enable", "elbow_flex", 1)
    bus.sync_write("goal_position", {"elbow_flex": 2100})
    time.sleep(0.05)  # XL330-M288 at ~7000 ticks/s covers 100 ticks in ~15 ms
    assert bus.read("present_position", "elbow_flex") == 2100
    assert emulator.servo(3).get("goal_position") == 2100


def test_eeprom_is_locked_while_torque_is_on(bus):
    bus.write("torque_enable", "wrist_roll", 1)
    with pytest.raises(ServoStatusError, match=r"servo 5 \(wrist_roll\).*access error") as info:
        bus.write("operating_mode", "wrist_roll", 4)
    assert info.value.servo_id == 5 and info.value.error == p.ERR_ACCESS
    bus.write("torque_enable", "wrist_roll", 0)
    bus.write("operating_mode", "wrist_roll", 4)
    bus.write("torque_enable", "gripper", 1)  # factory position mode: goals within the limits
    with pytest.raises(ServoStatusError, match="data limit error"):
        bus.write("goal_position", "gripper", 5000)
    with pytest.raises(ValueError, match="read-only"):
        bus.write("present_position", "gripper", 1)


def test_transient_faults_are_retried(emulator, bus):
    emulator.drop_replies(3)
    assert bus.read("present_position", "elbow_flex") == 2000
    emulator.corrupt_replies(4)
    emulator.truncate_replies(2)
    assert bus.sync_read("present_position")["wrist_flex"] == 2500
    emulator.delay_replies(1, 0.005)  # late, but inside the SDK's ~34 ms packet timeout
    assert bus.read("present_position", 1) == 1000


def test_persistent_faults_raise_errors_naming_the_servo(emulator, bus):
    emulator.drop_replies(3, count=2)
    with pytest.raises(ServoNoReply, match=r"servo 3 \(elbow_flex\) did not answer.*2 tries"):
        bus.read("present_position", "elbow_flex")
    emulator.corrupt_replies(6, count=2)
    with pytest.raises(ServoCorruptReply, match=r"servo 6 \(gripper\).*corrupted") as info:
        bus.sync_read("present_position")
    assert info.value.joint == "gripper"
    emulator.delay_replies(2, 0.5)  # later than both tries' timeouts (~0.2 s each)
    with pytest.raises(ServoNoReply, match="shoulder_lift"):
        bus.read("present_position", 2)
    time.sleep(0.3)
    assert bus.read("present_position", 2) == 1500  # the stale reply was flushed


def test_sync_reads_of_two_buses_go_out_together(emulator, bus):
    from jenkins_env.hw.bus import sync_read_together

    with (
        BusEmulator.koch("leader", positions=[2100] * 6) as other,
        MotorBus.koch(other.port, "leader", retries=1, latency_ms=LATENCY_MS) as leader,
    ):
        mine, theirs = sync_read_together(
            [(bus, "present_position", None), (leader, "present_position", ["gripper"])]
        )
        assert mine == bus.sync_read("present_position") and theirs == {"gripper": 2100}
        emulator.corrupt_replies(6)  # retried, on its own bus
        other.vanish(6)
        mine, theirs = sync_read_together(
            [(bus, "present_position", None), (leader, "present_position", None)]
        )
        assert mine["gripper"] == 3500
        assert isinstance(theirs, ServoNoReply) and theirs.joint == "gripper"
        assert bus.sync_read("present_position")["gripper"] == 3500  # both ports still usable
        with pytest.raises(ServoNoReply, match="gripper"):
            leader.sync_read("present_position")


def test_hardware_alert_names_the_cause_and_reboot_clears_it(emulator, bus):
    emulator.hardware_alert(4)
    with pytest.raises(HardwareAlert, match=r"servo 4 \(wrist_flex\).*overheating"):
        bus.sync_read("present_position")
    bus.reboot("wrist_flex")
    assert bus.read("present_position", "wrist_flex") == 2500


def test_vanished_servo_times_out(emulator, bus):
    emulator.vanish(2)
    start = time.monotonic()
    with pytest.raises(ServoNoReply, match="shoulder_lift"):
        bus.sync_read("present_position")
    assert time.monotonic() - start < 2.0


def test_malformed_replies_never_crash_the_reader(emulator):
    rng = random.Random(7)

    def mangle(packet: bytes) -> bytes:
        choice = rng.randrange(5)
        if choice == 0:  # random bytes
            return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 30)))
        if choice == 1:  # truncated anywhere
            return packet[: rng.randrange(1, len(packet))]
        if choice == 2:  # valid CRC, data too short (the SDK would index past it)
            return p.build_status(packet[4], 0, b"\x01")
        if choice == 3:  # valid CRC, absurd length field
            body = packet[:5] + b"\xff\x03" + packet[7:-2]
            return body + p.crc16(body).to_bytes(2, "little")
        return b"\xff\xff\xfd" + packet  # a stray header in front

    with MotorBus.koch(emulator.port, "follower", retries=0) as bus:
        for _ in range(30):
            emulator.mangle_replies(3, mangle)
            try:
                value = bus.read("present_position", 3)
            except BusError:
                continue
            assert value == 2000
    with MotorBus.koch(emulator.port, "follower", retries=2, latency_ms=LATENCY_MS) as bus:
        assert bus.read("present_position", 3) == 2000


def test_port_errors_are_clear():
    with pytest.raises(PortError, match="cannot open serial port '/dev/nonexistent'"):
        MotorBus("/dev/nonexistent").open()
    with pytest.raises(ValueError, match="valid: 9600"):
        MotorBus("/dev/null", baudrate=12345)
    with pytest.raises(PortError, match="not open"):
        MotorBus("/dev/null").read("present_position", 1)


def test_bus_is_safe_to_share_between_threads(emulator, bus):
    errors = []

    def reader():
        try:
            for _ in range(20):
                assert bus.sync_read("present_position")["gripper"] == 3500
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=reader) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(5)
    assert not errors and not any(t.is_alive() for t in threads)
