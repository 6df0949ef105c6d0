"""The dm_env adapter: dm_env's own test mixin, and the same episode as the gym env."""

import unittest

import gymnasium as gym
import numpy as np
from dm_env import StepType, test_utils

import jenkins_env  # noqa: F401  (registers the envs)
from jenkins_env.envs.dm_env_adapter import JenkinsDmEnv

KWARGS = {"encoder": "analytic", "center_hold_s": 0.04, "delay_s": (0.0, 0.0), "max_episode_s": 0.3}


class JenkinsDmEnvTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return JenkinsDmEnv(seed=0, **KWARGS)

    def make_action_sequence(self):
        for _ in range(40):  # longer than an episode: exercises LAST and the restart after it
            yield self.make_action()


def test_dm_env_plays_the_gym_episode_with_the_same_seed():
    dm = JenkinsDmEnv(seed=5, **KWARGS)
    env = gym.make("JenkinsReach-v0", **KWARGS)
    step = dm.reset()
    observation, info = env.reset(seed=5)
    while True:
        np.testing.assert_array_equal(step.observation, observation)
        action = info["intended_velocity"]
        step = dm.step(action)
        observation, reward, terminated, truncated, info = env.step(action)
        assert step.reward == reward
        np.testing.assert_array_equal(dm.last_info["follower_ee"], info["follower_ee"])
        if terminated or truncated:
            assert step.step_type == StepType.LAST
            assert step.discount == (0.0 if terminated else 1.0)
            break
    assert dm.step(action).step_type == StepType.FIRST
    dm.close()
    env.close()
