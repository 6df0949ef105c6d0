"""``jenkins teleop`` over two emulated buses: scripted leader motion, the follower follows.

Teleoperation is the env's closed loop (hardware backend, live user) run by the evaluation
runner, so these tests read what it did from the runner's recording and the env's plant.
"""

import json
import os
import signal
import threading

import numpy as np
import pytest

from jenkins_env.checkpoint import save_checkpoint
from jenkins_env.commands.teleop import main as teleop_main
from jenkins_env.constants import JOINT_NAMES
from jenkins_env.decoders import fit_ridge
from jenkins_env.encoders import AnalyticEncoder
from jenkins_env.envs.config import EnvConfig
from jenkins_env.filters import CursorFilter
from jenkins_env.hw.calibration import Calibration, JointCalibration, model_mid_range
from jenkins_env.hw.control_table import ARM_MODELS, SERVO_IDS
from jenkins_env.hw.emulator import BusEmulator, sine_motion
from jenkins_env.hw.teleop import DeferredInterrupt, make_envs, plant_of, run

LEADER_POSE = np.array([0.0, -0.17, 0.09, 0.7, 0.0, -0.8])
LATENCY_MS = 100
"""Generous reply timeouts (~0.2 s): the emulator thread may wait for a busy CPU."""
CEILING_S = 120.0
"""Longest wait for an event of the loop; only a hang reaches it."""


def model_calibration(arm: str) -> Calibration:
    """Homing offsets 0, +-1000 ticks of range around the model's mid-range."""
    joints = tuple(
        JointCalibration(j, SERVO_IDS[j], m, 0, 1047, 3047, float(mid), 1)
        for j, m, mid in zip(JOINT_NAMES, ARM_MODELS[arm], model_mid_range(arm), strict=True)
    )
    return Calibration(arm, joints)


@pytest.fixture(scope="module")
def models(tiny_nwb, tmp_path_factory):
    """An analytic encoder and a ridge decoder fit to the tiny session, saved as checkpoints."""
    from jenkins_env.data import read_session

    session = read_session(tiny_nwb)
    encoder = AnalyticEncoder.fit(session.counts, session.velocity, session.trial_starts)
    decoder = fit_ridge(session.counts, session.velocity, session.trial_starts)
    folder = tmp_path_factory.mktemp("models")
    save_checkpoint(folder / "encoder", encoder.to_checkpoint())
    save_checkpoint(folder / "decoder", decoder.to_checkpoint())
    return encoder, decoder, folder


@pytest.fixture
def buses():
    with BusEmulator.koch("leader") as leader, BusEmulator.koch("follower") as follower:
        # A person holds the leader still, swinging the base and the shoulder.
        ticks = model_calibration("leader").to_ticks(LEADER_POSE)
        for servo_id, tick in zip(range(1, 7), ticks.tolist(), strict=True):
            leader.set_motion(servo_id, lambda t, c=tick: c)
        leader.set_motion(1, sine_motion(ticks[0], 250, 2.0))
        leader.set_motion(2, sine_motion(ticks[1], 120, 2.0, phase=1.5))
        yield leader, follower


@pytest.fixture
def calibrations(tmp_path):
    return {
        f"{arm}_calibration": str(model_calibration(arm).save(tmp_path / f"{arm}.json"))
        for arm in ("leader", "follower")
    }


@pytest.fixture
def envs(models, buses, calibrations):
    leader_bus, follower_bus = buses
    envs = make_envs(
        leader_bus.port,
        follower_bus.port,
        encoder=str(models[2] / "encoder"),
        latency_ms=LATENCY_MS,
        **calibrations,
    )
    yield envs
    envs.close()


def test_follower_follows_the_leader_through_encoder_and_decoder(models, buses, envs):
    _, decoder, _ = models
    _, follower_bus = buses
    result, recording = run(envs, decoder, seconds=3.0, seed=3)
    plant = plant_of(envs)
    after = recording.infos[1:]  # what each tick reported
    leader_v = np.array(recording.intended)
    decoded_v = np.array(recording.decoded)
    cursor = np.array([info["cursor"] for info in after])
    follower_ee = np.array([info["follower_ee"] for info in after])
    follower_q = np.array([info["follower_q"] for info in after])
    present, planned = plant.follower.read_joints(), plant.ik["follower"].q
    assert result["ticks"] == 150 and result["timing"]["ticks"] == 150
    assert not result["interrupted"] and result["ik_not_converged"] == 0
    # The user is the leader: what is encoded is the leader's measured FK velocity.
    assert result["leader_speed_mean_m_s"] > 0.01
    for info in after:
        np.testing.assert_array_equal(info["intended_velocity"], info["leader_velocity"])
    # Swinging the leader's base makes sideways hand velocity, decoded back from the spikes...
    assert np.corrcoef(leader_v[:, 0], decoded_v[:, 0])[0, 1] > 0.4
    # ...the cursor goes where a perfect decoder would have taken it...
    perfect = CursorFilter(EnvConfig().cursor_filter())
    ideal = np.array([perfect.step(v) for v in leader_v])
    assert np.corrcoef(ideal[:, 0], cursor[:, 0])[0, 1] > 0.4
    # ...and the follower goes with the cursor, on its bus.
    assert np.corrcoef(cursor[:, 0], follower_ee[:, 0])[0, 1] > 0.9
    assert np.ptp(follower_q[25:, 0]) > 0.2
    assert np.allclose(present[:5], planned[:5], atol=0.05)
    # The follower's gripper follows the leader's trigger.
    trigger = plant.leader.trigger(after[-1]["leader_q"])
    low, high = plant.follower.lower_limits[-1], plant.follower.upper_limits[-1]
    assert 0 < trigger < 1
    assert present[-1] == pytest.approx(low + trigger * (high - low), abs=0.05)
    envs.close()
    assert all(v == 0 for v in follower_bus.torque().values())


class _Announcing:
    """The ridge decoder, calling ``announce()`` at its step ``n`` (the runner copies decoders,
    so the announcement is a plain function: copies share it)."""

    def __init__(self, decoder, n: int, announce):
        self.decoder, self.n, self.steps, self.announce = decoder, n, 0, announce

    def reset(self):
        self.decoder.reset()

    def step(self, counts):
        self.steps += 1
        if self.steps == self.n:
            self.announce()
        return self.decoder.step(counts)


def test_ctrl_c_stops_the_loop_cleanly_with_torque_off(models, buses, envs):
    _, decoder, _ = models
    _, follower_bus = buses
    reached = threading.Event()

    def press_ctrl_c():  # a person, at any moment of the loop after step 30 was decoded
        if reached.wait(CEILING_S):
            os.kill(os.getpid(), signal.SIGINT)

    presser = threading.Thread(target=press_ctrl_c, daemon=True)
    presser.start()
    try:
        result, _ = run(envs, _Announcing(decoder, 30, lambda: reached.set()), seconds=None)
    finally:
        presser.join(CEILING_S)
    # The loop stopped between two ticks: every tick it began, it finished.
    assert result["interrupted"] and result["ticks"] >= 30
    assert result["timing"]["ticks"] == result["ticks"]
    envs.close()
    assert all(v == 0 for v in follower_bus.torque().values())


def test_a_second_ctrl_c_interrupts_at_once():
    with DeferredInterrupt() as interrupt:
        signal.raise_signal(signal.SIGINT)
        assert interrupt.requested
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_teleop_command_reports_loop_timing_and_leaves_torque_off(
    models, buses, calibrations, capsys
):
    _, _, folder = models
    leader_bus, follower_bus = buses
    argv = ["--leader", leader_bus.port, "--follower", follower_bus.port, "--seconds", "1"]
    argv += ["--leader-calibration", calibrations["leader_calibration"]]
    argv += ["--follower-calibration", calibrations["follower_calibration"]]
    argv += ["--encoder", str(folder / "encoder"), "--decoder", str(folder / "decoder"), "--json"]
    argv += ["--latency-ms", str(LATENCY_MS)]
    assert teleop_main(argv, "jenkins teleop") == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    timing = result["timing"]
    assert result["ticks"] == 50 and timing["ticks"] == 50 and not result["interrupted"]
    assert {"work_median_ms", "work_p99_ms", "missed_ticks"} <= set(timing)
    assert timing["budget_ms"] == 20.0
    assert {"decoded_r2", "leader_speed_mean_m_s", "ik_not_converged"} <= set(result)
    assert result["encoder"] == "encoder/analytic" and result["decoder"] == "decoder/ridge"
    assert all(v == 0 for v in follower_bus.torque().values())


def test_teleop_fails_clearly_when_the_follower_vanishes(models, buses, calibrations, capsys):
    _, _, folder = models
    leader_bus, follower_bus = buses
    argv = ["--leader", leader_bus.port, "--follower", follower_bus.port, "--seconds", "2"]
    argv += ["--leader-calibration", calibrations["leader_calibration"]]
    argv += ["--follower-calibration", calibrations["follower_calibration"]]
    argv += ["--encoder", str(folder / "encoder"), "--decoder", str(folder / "decoder"), "--json"]
    argv += ["--latency-ms", str(LATENCY_MS)]
    follower_bus.vanish(3, after_s=0.8)  # connecting takes ~0.2 s, resetting a few ticks
    assert teleop_main(argv, "jenkins teleop") == 1
    captured = capsys.readouterr()
    error = json.loads(captured.out.splitlines()[-1])["error"]
    assert "servo 3 (elbow_flex) did not answer" in error
    assert "loop timing" in captured.err
    assert all(follower_bus.torque()[i] == 0 for i in (1, 2, 4, 5, 6))
