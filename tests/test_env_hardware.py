"""The hardware backend over the Dynamixel bus emulator: same env, real-time ticks."""

import numpy as np
import pytest

from jenkins_env.envs.reach import JenkinsReachEnv

pytest.importorskip("dynamixel_sdk")


def _calibration(tmp_path, arm):
    from jenkins_env.constants import JOINT_NAMES
    from jenkins_env.hw.calibration import Calibration, JointCalibration
    from jenkins_env.hw.control_table import ARM_MODELS, SERVO_IDS

    joints = tuple(
        JointCalibration(j, SERVO_IDS[j], m, 0, 1047, 3047)
        for j, m in zip(JOINT_NAMES, ARM_MODELS[arm], strict=True)
    )
    return Calibration(arm, joints).save(tmp_path / f"{arm}.json")


@pytest.mark.slow
def test_hardware_backend_drives_the_emulated_follower(tmp_path):
    from jenkins_env.hw.emulator import BusEmulator

    with BusEmulator.koch("follower") as follower, BusEmulator.koch("leader") as leader:
        env = JenkinsReachEnv(
            encoder="analytic",
            backend="hardware",
            follower_port=follower.port,
            follower_calibration=str(_calibration(tmp_path, "follower")),
            leader_port=leader.port,
            leader_calibration=str(_calibration(tmp_path, "leader")),
            max_episode_s=0.2,
            latency_ms=100,
        )
        try:
            observation, info = env.reset(seed=0)
            start = info["follower_q"]
            for _ in range(10):
                observation, reward, terminated, truncated, info = env.step(
                    info["intended_velocity"]
                )
            assert truncated and env.observation_space.contains(observation)
            assert reward == sum(info["reward_terms"].values())
            assert np.all(np.isfinite(info["follower_ee_world"])) and start.shape == (6,)
        finally:
            env.close()
        assert all(v == 0 for v in follower.torque().values())


def test_hardware_backend_needs_a_port_and_no_camera():
    with pytest.raises(ValueError, match="follower_port"):
        JenkinsReachEnv(encoder="analytic", backend="hardware")
    with pytest.raises(ValueError, match="needs backend='sim'"):
        JenkinsReachEnv(
            encoder="analytic",
            backend="hardware",
            follower_port="/dev/null",
            render_mode="rgb_array",
        )
