"""JenkinsReach-v0 / JenkinsTrack-v0: the ecosystem's checkers, determinism, reward, oracle."""

import gymnasium as gym
import numpy as np
import pytest

import jenkins_env  # noqa: F401  (registers the envs)
from jenkins_env.errors import CheckpointError
from jenkins_env.evaluation.controllers import resolve_decoder
from jenkins_env.evaluation.metrics import r2_score
from jenkins_env.evaluation.runner import Recording, make_envs, run_wave
from jenkins_env.evaluation.suite import Task
from jenkins_env.policies import RandomPolicy

ENCODER = "analytic"
SHORT = {"encoder": ENCODER, "center_hold_s": 0.1, "delay_s": (0.1, 0.2)}


@pytest.fixture(scope="module")
def env():
    env = gym.make("JenkinsReach-v0", **SHORT)
    yield env
    env.close()


def test_gymnasium_and_sb3_checkers_pass(env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_spaces_and_docstring(env):
    assert env.observation_space == gym.spaces.Box(0, 8, (192,), np.float32)
    assert env.action_space == gym.spaces.Box(-1.5, 1.5, (2,), np.float32)
    doc = type(env.unwrapped).__doc__
    for section in (
        "## Description",
        "## Action Space",
        "## Observation Space",
        "## Rewards",
        "## Starting State",
        "## Episode End",
        "## Arguments",
        "## Version History",
    ):
        assert section in doc


def _trajectory(env, seed, steps=40):
    observation, info = env.reset(seed=seed)
    rows = [observation]
    for _ in range(steps):
        observation, reward, terminated, truncated, info = env.step(info["intended_velocity"])
        rows.append(np.concatenate([observation, [reward], info["follower_ee"]]))
        if terminated or truncated:
            break
    return rows


def test_same_seed_same_trajectory_and_observations_never_share_memory(env):
    first, second = _trajectory(env, seed=7), _trajectory(env, seed=7)
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _trajectory(env, seed=8)
    assert not all(np.array_equal(a, b) for a, b in zip(first, other, strict=False))
    observation, info = env.reset(seed=1)
    following, *_ = env.step(info["intended_velocity"])
    assert not np.shares_memory(observation, following)


def test_randomness_comes_only_from_the_env_generator(env):
    import torch

    np.random.seed(0)  # noqa: NPY002 - the global generators must not matter
    torch.manual_seed(0)
    first = _trajectory(env, seed=3, steps=10)
    np.random.seed(1)  # noqa: NPY002
    torch.manual_seed(1)
    second = _trajectory(env, seed=3, steps=10)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_reward_is_exactly_the_sum_of_its_terms(env):
    observation, info = env.reset(seed=2)
    policy = RandomPolicy(seed=0)
    for _ in range(30):
        observation, reward, terminated, truncated, info = env.step(policy.act(observation, info))
        assert set(info["reward_terms"]) == {"distance", "success", "effort"}
        assert reward == sum(info["reward_terms"].values())


def test_bad_actions_raise_a_clear_value_error(env):
    env.reset(seed=0)
    for bad, message in (
        ([np.nan, 0.0], "finite"),
        ([np.inf, 0.0], "finite"),
        ([0.1, 0.2, 0.3], "shape"),
        (np.zeros((1, 2)), "shape"),
        ("fast", "2 numbers"),
    ):
        with pytest.raises(ValueError, match=message):
            env.step(bad)


def _episodes(decoder, env_id="JenkinsReach-v0", seeds=range(8), **kwargs) -> list[Recording]:
    """Run ``decoder`` through the evaluation runner (the one episode loop) on ``seeds``."""
    task = Task("test", env_id, "reach", seeds[0], len(seeds), {**SHORT, **kwargs})
    envs = make_envs(task, len(seeds))
    recordings = [Recording(task, k, seed) for k, seed in enumerate(task.seeds())]
    try:
        run_wave(envs, resolve_decoder(decoder, n_units=192), recordings)
    finally:
        envs.close()
    return recordings


@pytest.mark.parametrize("kwargs", [{}, {"intention": "open_loop"}, {"decay": 0.95}])
def test_the_oracle_succeeds_on_nearly_every_episode(kwargs):
    recordings = _episodes("oracle", **kwargs)
    assert sum(r.infos[-1]["is_success"] for r in recordings) >= 7
    assert all(len(r.decoded) < 200 for r in recordings if r.infos[-1]["is_success"])


def test_the_oracle_action_is_the_leaders_velocity():
    """The leader is the user's hand: it moves by exactly the intended velocity."""
    recordings = _episodes("oracle")
    actions = np.concatenate([r.decoded for r in recordings])
    leader = np.concatenate([[info["leader_velocity"] for info in r.infos[1:]] for r in recordings])
    assert r2_score(leader, actions) >= 0.99


def test_random_policy_rarely_succeeds():
    recordings = _episodes("random", seeds=range(2))
    assert not any(r.infos[-1]["is_success"] for r in recordings)


def test_info_holds_the_documented_keys(env):
    _, info = env.reset(seed=0)
    for key in (
        "intended_velocity",
        "leader_velocity",
        "cursor",
        "seen_follower",
        "predicted_cursor",
        "target",
        "target_world",
        "follower_ee",
        "follower_ee_world",
        "leader_ee",
        "leader_ee_world",
        "phase",
        "success",
        "is_success",
        "reward_terms",
        "follower_q",
        "leader_q",
    ):
        assert key in info
    assert info["phase"] == "center_hold"
    assert info["follower_ee"].shape == (2,) and info["follower_ee_world"].shape == (3,)


def test_obs_window_stacks_the_last_bins():
    env = gym.make("JenkinsReach-v0", **SHORT, obs_window=5)
    observation, info = env.reset(seed=0)
    assert observation.shape == (5, 192) and not observation[:-1].any()
    newer, *_ = env.step(info["intended_velocity"])
    np.testing.assert_array_equal(newer[-2], observation[-1])
    assert env.observation_space.contains(newer)
    env.close()


def test_unknown_keyword_and_missing_checkpoint_get_clear_messages(tmp_path):
    with pytest.raises(TypeError, match="valid env arguments"):
        gym.make("JenkinsReach-v0", encoder=ENCODER, n_target=4)
    with pytest.raises(CheckpointError, match="jenkins train encoder"):
        gym.make("JenkinsReach-v0", encoder=str(tmp_path / "no_such_encoder"))


def test_tracking_env_follows_the_circle_with_the_oracle():
    (result,) = _episodes("oracle", "JenkinsTrack-v0", seeds=[0], max_episode_s=3.0)
    assert len(result.decoded) == 150 and result.infos[-1]["is_success"]
    assert result.infos[-1]["phase"] == "track" and result.infos[-1]["target_index"] == -1
    radius = np.linalg.norm(result.infos[-1]["target"])
    assert np.isclose(radius, 0.08)


def test_rgb_array_rendering():
    env = gym.make("JenkinsReach-v0", encoder=ENCODER, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
