"""Calibration, the follower ``DynamixelArm`` and the leader reader over the emulated bus."""

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from jenkins_env.arm import Arm
from jenkins_env.commands.calibrate import main as calibrate_main
from jenkins_env.constants import JOINT_NAMES
from jenkins_env.errors import JenkinsError
from jenkins_env.hw.bus import HardwareAlert, ServoNoReply
from jenkins_env.hw.calibration import (
    Calibration,
    CalibrationError,
    JointCalibration,
    load_calibration,
)
from jenkins_env.hw.control_table import ARM_MODELS, CURRENT_POSITION_MODE, SERVO_IDS
from jenkins_env.hw.emulator import BusEmulator, sine_motion
from jenkins_env.hw.follower import DynamixelArm
from jenkins_env.hw.leader import LeaderArm
from jenkins_env.hw.safety import NotCalibratedError
from jenkins_env.kinematics import joint_limits

START = [1000, 1500, 2000, 2500, 3000, 3500]
LATENCY_MS = 100
"""Generous reply timeouts (~0.2 s): the emulator thread may wait for a busy CPU."""


def simple_calibration(arm: str, offsets=(0,) * 6) -> Calibration:
    joints = tuple(
        JointCalibration(j, SERVO_IDS[j], m, int(o), 1047, 3047)
        for j, m, o in zip(JOINT_NAMES, ARM_MODELS[arm], offsets, strict=True)
    )
    return Calibration(arm, joints)


def wait_for(condition, timeout_s=10.0):
    """True once ``condition()`` holds; False after ``timeout_s`` (a ceiling for a busy CPU)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def torque_off(emulator, ids=range(1, 7)):
    return wait_for(lambda: all(emulator.torque()[i] == 0 for i in ids))


@pytest.fixture
def emulator():
    with BusEmulator.koch("follower", positions=START) as emu:
        yield emu


@pytest.fixture
def arm(emulator):
    offsets = [2047 - s for s in START]
    with DynamixelArm.connect(
        emulator.port, simple_calibration("follower", offsets), latency_ms=LATENCY_MS
    ) as arm:
        yield arm


def test_calibrate_command_writes_a_file_that_loads(emulator, tmp_path, capsys):
    # The non-interactive run takes mid-range at once, then sweeps for 0.6 s: script the
    # person's sweep in the emulator, starting once the homing offsets are written.
    def sweep():
        assert wait_for(lambda: emulator.servo(6).get("homing_offset") == 2047 - 3500)
        for servo_id, start in zip(range(1, 7), START, strict=True):
            emulator.set_motion(servo_id, sine_motion(start, 400 + 50 * servo_id, 0.3))

    helper = threading.Thread(target=sweep)
    helper.start()
    out = tmp_path / "follower.json"
    argv = ["--port", emulator.port, "--arm", "follower", "--out", str(out)]
    argv += ["--latency-ms", str(LATENCY_MS), "--sweep-seconds", "0.6", "--json"]
    assert calibrate_main(argv, "jenkins calibrate") == 0
    helper.join(3)
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    calibration = load_calibration(out, "follower")
    for joint, start, servo_id in zip(calibration.joints, START, range(1, 7), strict=True):
        assert joint.homing_offset == 2047 - start
        amplitude = 400 + 50 * servo_id
        assert abs(joint.range_min - (2047 - amplitude)) < 40
        assert abs(joint.range_max - (2047 + amplitude)) < 40
    assert result["joints"]["gripper"]["homing_offset"] == 2047 - 3500
    mids = [j.mid_range_rad for j in calibration.joints]
    lower, upper = joint_limits("follower")
    assert np.allclose(mids, (lower + upper) / 2)  # the model's mid-range
    modes = [emulator.servo(i).get("operating_mode") for i in range(1, 7)]
    assert modes == [4, 4, 4, 4, 4, CURRENT_POSITION_MODE]
    assert all(emulator.servo(i).get("return_delay_time") == 0 for i in range(1, 7))
    assert torque_off(emulator)


def test_calibration_without_a_sweep_is_refused(emulator, tmp_path, capsys):
    argv = ["--port", emulator.port, "--arm", "follower", "--out", str(tmp_path / "c.json")]
    argv += ["--latency-ms", str(LATENCY_MS), "--sweep-seconds", "0.1"]
    assert calibrate_main(argv, "jenkins calibrate") == 1
    assert "moved less than" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()


def test_loading_validates_ids_models_and_arm(emulator, tmp_path):
    path = simple_calibration("follower").save(tmp_path / "f.json")
    raw = json.loads(path.read_text())
    raw["joints"]["elbow_flex"]["id"] = 9
    (tmp_path / "bad_id.json").write_text(json.dumps(raw))
    with pytest.raises(CalibrationError, match="elbow_flex: servo ID 9.*ID 3"):
        load_calibration(tmp_path / "bad_id.json")
    raw["joints"]["elbow_flex"] |= {"id": 3, "model": "XL330-M077"}
    (tmp_path / "bad_model.json").write_text(json.dumps(raw))
    with pytest.raises(CalibrationError, match="model 'XL330-M077'.*XL330-M288"):
        load_calibration(tmp_path / "bad_model.json")
    with pytest.raises(CalibrationError, match="for the follower arm, not the leader"):
        load_calibration(path, "leader")
    with pytest.raises(CalibrationError, match="no calibration file.*jenkins calibrate"):
        load_calibration(tmp_path / "missing.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(CalibrationError, match="not a JSON calibration file"):
        load_calibration(tmp_path / "junk.json")
    with pytest.raises(CalibrationError, match="for the leader arm, not the follower"):
        DynamixelArm.connect(emulator.port, simple_calibration("leader"), latency_ms=LATENCY_MS)
    # The leader's reader on the follower's bus: the servos' models do not match.
    with pytest.raises(CalibrationError, match="servo 1 .*1060.*XL330-M077.*leader arm on this"):
        LeaderArm.connect(emulator.port, simple_calibration("leader"), latency_ms=LATENCY_MS)
    assert torque_off(emulator)


def test_ticks_map_to_model_radians_through_mid_range_and_direction():
    joints = tuple(
        JointCalibration(j, SERVO_IDS[j], m, 0, 1047, 3047, 0.5, -1 if j == "elbow_flex" else 1)
        for j, m in zip(JOINT_NAMES, ARM_MODELS["follower"], strict=True)
    )
    calibration = Calibration("follower", joints)
    q = calibration.to_radians([2047 + 1024] * 6)
    assert q[0] == pytest.approx(0.5 + np.pi / 2) and q[2] == pytest.approx(0.5 - np.pi / 2)
    assert calibration.to_ticks(q).tolist() == [3071] * 6
    assert calibration.lower_limits[2] == pytest.approx(0.5 - 1000 * 2 * np.pi / 4096)
    assert np.all(calibration.lower_limits < 0.5) and np.all(calibration.upper_limits > 0.5)


def test_follower_reaches_commanded_targets(emulator, arm):
    assert isinstance(arm, Arm)
    assert np.allclose(arm.read_joints(), 0.0, atol=1e-3)  # homed: every joint at mid-range
    target = np.array([0.4, -0.3, 0.6, 0.2, -0.5, 0.3])
    for _ in range(20):
        sent = arm.send_targets(target)
        assert np.all(np.abs(sent - arm.read_joints()) <= arm.max_step + 0.02)
        arm.tick()
    assert np.allclose(sent, target)
    time.sleep(0.05)
    assert np.allclose(arm.read_joints(), target, atol=2e-3)
    stats = arm.clock.stats()
    assert stats["ticks"] == 20 and stats["budget_ms"] == 20.0


def test_targets_are_clipped_to_limits_and_max_step(arm):
    upper = arm.upper_limits
    assert np.allclose(upper, (3047 - 2047) * 2 * np.pi / 4096)
    first = arm.send_targets(np.full(6, 10.0))
    assert np.allclose(first, arm.max_step)
    q = arm.reset(np.full(6, 10.0))  # reset goes step by step to the clipped pose
    assert np.allclose(q, upper, atol=2e-3)
    with pytest.raises(ValueError, match="not finite at shoulder_pan"):
        arm.send_targets(np.array([np.nan, 0, 0, 0, 0, 0]))


def test_no_motion_before_calibration(emulator):
    with DynamixelArm.connect(emulator.port, latency_ms=LATENCY_MS) as arm:
        with pytest.raises(NotCalibratedError, match="jenkins calibrate"):
            arm.send_targets(np.zeros(6))
        assert emulator.torque() == dict.fromkeys(range(1, 7), 0)
        arm.load_calibration(simple_calibration("follower"))
        assert wait_for(lambda: all(emulator.torque().values()))
    assert torque_off(emulator)


def test_torque_goes_off_on_close_and_on_bus_errors(emulator, arm):
    assert wait_for(lambda: all(emulator.torque().values()))
    emulator.hardware_alert(3)
    with pytest.raises(HardwareAlert, match=r"servo 3 \(elbow_flex\).*overheating"):
        arm.read_joints()
    assert torque_off(emulator)
    with pytest.raises(JenkinsError, match="torque is off.*re-arm"):
        arm.send_targets(np.zeros(6))
    arm.close()
    arm.close()  # idempotent
    with pytest.raises(JenkinsError, match="closed"):
        arm.send_targets(np.zeros(6))


def test_torque_goes_off_after_ctrl_c_inside_a_sync_write(emulator, arm, monkeypatch):
    import dynamixel_sdk as sdk

    assert wait_for(lambda: all(emulator.torque().values()))
    q = arm.read_joints()
    send = sdk.Protocol2PacketHandler.txPacket

    def interrupted(self, port, packet):
        send(self, port, packet)
        raise KeyboardInterrupt  # after the bytes left, before the SDK clears its busy flag

    monkeypatch.setattr(sdk.Protocol2PacketHandler, "txPacket", interrupted)
    with pytest.raises(KeyboardInterrupt):
        arm.send_targets(q)
    monkeypatch.setattr(sdk.Protocol2PacketHandler, "txPacket", send)
    arm.close()
    assert torque_off(emulator)


def test_vanishing_servo_mid_run_stops_the_arm_without_hanging(emulator, arm):
    emulator.vanish(4, after_s=0.1)
    start = time.monotonic()
    with pytest.raises(ServoNoReply, match=r"servo 4 \(wrist_flex\)"):
        for _ in range(50):
            arm.send_targets(arm.read_joints() + 0.01)
            arm.tick()
    assert time.monotonic() - start < 3.0
    assert torque_off(emulator, ids=(1, 2, 3, 5, 6))
    arm.close()
    assert not arm.watchdog.running
    assert not [t for t in threading.enumerate() if t.name == "jenkins-watchdog" and t.is_alive()]


def test_watchdog_holds_position_when_the_loop_stalls(emulator):
    calibration = simple_calibration("follower", [2047 - s for s in START])
    with DynamixelArm.connect(
        emulator.port, calibration, max_step=3.0, latency_ms=LATENCY_MS
    ) as arm:
        goal = 3047  # the calibrated limit, 1.53 rad away: the servos need 0.14-0.25 s
        arm.send_targets(np.full(6, 3.0))
        # The loop stalls: no tick for longer than 20 ms + the 30 ms margin.
        assert wait_for(lambda: arm.watchdog.trips == 1)

        def held():
            return [emulator.servo(i).get("goal_position") for i in range(1, 7)]

        assert wait_for(lambda: all(2047 <= h < goal for h in held())), held()  # pulled back
        arm.tick()
        assert not arm.watchdog.tripped
        sent = arm.send_targets(np.full(6, 3.0))  # the step limit counts from the hold
        assert np.all(sent <= arm.calibration.to_radians(held()) + 3.0 + 1e-9)


def test_torque_goes_off_at_interpreter_exit(emulator, tmp_path):
    path = simple_calibration("follower", [2047 - s for s in START]).save(tmp_path / "f.json")
    code = (
        "from jenkins_env.hw.follower import DynamixelArm\n"
        f"arm = DynamixelArm.connect({emulator.port!r}, {str(path)!r}, latency_ms={LATENCY_MS})\n"
        "arm.send_targets(arm.read_joints())\n"
        "print('torque on')\n"
    )
    # Control: a process killed without running exit handlers leaves the torque on.
    killed = code + "import os; os._exit(0)\n"
    out = subprocess.run(
        [sys.executable, "-c", killed], capture_output=True, text=True, timeout=120
    )
    assert "torque on" in out.stdout, out.stderr
    assert all(emulator.torque().values())  # the process is gone: nothing can turn it off now
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert torque_off(emulator)


def test_leader_reads_radians_with_torque_off():
    with BusEmulator.koch("leader") as emu:
        with LeaderArm.connect(
            emu.port, simple_calibration("leader"), latency_ms=LATENCY_MS
        ) as leader:
            assert np.allclose(leader.read_joints(), 0.0)
            emu.servo(2).place(2047 + 512)  # a quarter turn by hand
            emu.servo(6).place(3047)
            q = leader.read_joints()
            assert q[1] == pytest.approx(np.pi / 4) and leader.trigger(q) == 1.0
            assert emu.torque() == dict.fromkeys(range(1, 7), 0)
