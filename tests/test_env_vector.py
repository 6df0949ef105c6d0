"""The native vector env: one batched encoder call, and step-for-step equal to single envs."""

import gymnasium as gym
import numpy as np
import pytest

import jenkins_env  # noqa: F401  (registers the envs)
from jenkins_env.envs.vector import JenkinsVectorEnv

ENCODER = "analytic"
# Short episodes so that every copy finishes (and autoresets) within the test.
KWARGS = {"encoder": ENCODER, "center_hold_s": 0.04, "delay_s": (0.0, 0.1), "max_episode_s": 0.5}


def test_vector_env_equals_single_envs_with_the_same_seeds():
    n, seed, steps = 3, 11, 40
    vec = gym.make_vec(
        "JenkinsReach-v0", num_envs=n, vectorization_mode="vector_entry_point", **KWARGS
    )
    assert isinstance(vec, JenkinsVectorEnv)
    singles = [gym.make("JenkinsReach-v0", **KWARGS) for _ in range(n)]
    calls = []
    step = vec.encoder.step
    vec.encoder.step = lambda lookahead, rngs: calls.append(len(rngs)) or step(lookahead, rngs)

    vec_obs, vec_info = vec.reset(seed=seed)
    single = [env.reset(seed=seed + i) for i, env in enumerate(singles)]
    done = np.zeros(n, dtype=bool)
    episodes_ended = 0
    for _ in range(steps):
        for i in range(n):
            np.testing.assert_array_equal(vec_obs[i], single[i][0])
        actions = np.stack([vec_info["intended_velocity"][i] for i in range(n)])
        vec_obs, rewards, terminated, truncated, vec_info = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step started the next episode
                single[i] = env.reset()
                assert rewards[i] == 0 and not terminated[i] and not truncated[i]
            else:
                obs, reward, term, trunc, info = env.step(actions[i])
                single[i] = (obs, info)
                assert rewards[i] == reward and terminated[i] == term and truncated[i] == trunc
        done = terminated | truncated
        episodes_ended += int(done.sum())
    assert episodes_ended >= n
    assert calls == [n] * (steps + 1)
    vec.close()
    for env in singles:
        env.close()


def test_vector_env_spaces_and_bad_actions():
    vec = JenkinsVectorEnv(2, **KWARGS, obs_window=3)
    observations, _ = vec.reset(seed=0)
    assert observations.shape == (2, 3, 192) and vec.observation_space.contains(observations)
    with pytest.raises(ValueError, match=r"shape \(num_envs, 2\)"):
        vec.step(np.zeros(2))
    with pytest.raises(ValueError, match="env 1: action must be finite"):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    vec.close()


def test_track_vector_env():
    vec = gym.make_vec(
        "JenkinsTrack-v0", num_envs=2, vectorization_mode="vector_entry_point", encoder=ENCODER
    )
    _, info = vec.reset(seed=0)
    assert vec.config.task == "track" and list(info["phase"]) == ["ramp", "ramp"]
    vec.close()


def _run(vec, steps, seed=5):
    """Every observation, reward, flag and info of ``steps`` steps of ``vec`` (noisy actions)."""
    observations, infos = vec.reset(seed=seed)
    out = [(observations, infos)]
    for t in range(steps):
        actions = np.asarray(infos["intended_velocity"]) + 0.2 * np.sin(t + np.arange(2))
        result = vec.step(actions)
        infos = result[4]
        out.append(result)
    vec.close()
    return out


def _assert_same(a, b):
    if isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            _assert_same(a[key], b[key])
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape
        if a.dtype == object:
            assert a.tolist() == b.tolist()
        else:
            assert a.tobytes() == b.tobytes()


def test_worker_processes_give_the_same_numbers_as_one_process():
    n, steps = 5, 30  # every copy ends an episode and autoresets at least once
    one = _run(JenkinsVectorEnv(n, **KWARGS), steps)
    vec = JenkinsVectorEnv(n, workers=3, **KWARGS)
    assert vec.workers == 3
    with pytest.raises(AttributeError, match="workers=3"):
        vec.loops  # noqa: B018 - the copies live in other processes
    _assert_same(_run(vec, steps), one)
    assert JenkinsVectorEnv(2, workers="auto", **KWARGS).workers <= 2
    with pytest.raises(ValueError, match="workers must be"):
        JenkinsVectorEnv(2, workers=0, **KWARGS)


def test_a_workers_bad_action_names_its_env():
    vec = JenkinsVectorEnv(3, workers=2, **KWARGS)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="env 2: action must be finite"):
        vec.step(np.array([[0.0, 0.0], [0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match="env 0: action must be finite"):
        vec.step(np.array([[np.nan, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    assert vec.step(np.zeros((3, 2)))[0].shape == (3, 192)  # the workers' pipes stay in step
    with pytest.raises(ValueError, match="must pickle"):
        vec.reset(seed=0, options={"path": lambda t: np.zeros((len(t), 2))})
    vec.close()


def test_batched_infos_are_gymnasiums():
    from jenkins_env.envs.vector import _add_infos, batch_infos

    env = gym.make("JenkinsReach-v0", **KWARGS)
    infos = [env.reset(seed=s)[1] for s in range(3)]
    infos.append(env.step(np.array([0.1, 0.0]))[4])
    _assert_same(batch_infos(infos), _add_infos(infos))
    infos[1] = {**infos[1], "t": 1}  # a copy whose value type differs: gymnasium's casting
    _assert_same(batch_infos(infos), _add_infos(infos))
    env.close()
