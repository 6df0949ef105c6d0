"""The env's pure pieces: config, tasks, intention, reward, policies (no physics, no encoder)."""

from dataclasses import replace

import numpy as np
import pytest

from jenkins_env.constants import BIN_S, LOOKAHEAD_BINS
from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.intention import Intention, MinimumJerkReach, minimum_jerk
from jenkins_env.envs.reward import REWARD_TERMS, reward_terms, total_reward
from jenkins_env.envs.task import CenterOutTask, CirclePath, TrackTask
from jenkins_env.filters import CursorFilter, CursorFilterConfig
from jenkins_env.policies import OraclePolicy, RandomPolicy


def test_config_rejects_bad_values_with_a_clear_message():
    with pytest.raises(ValueError, match="intention must be one of"):
        EnvConfig(intention="closed")
    with pytest.raises(ValueError, match="decay must be in"):
        EnvConfig(decay=1.5)
    with pytest.raises(ValueError, match="delay_s"):
        EnvConfig(delay_s=(0.5, 0.1))
    with pytest.raises(ValueError, match="obs_window"):
        EnvConfig(obs_window=0)
    with pytest.raises(ValueError, match="follower_port"):
        EnvConfig(backend="hardware")
    with pytest.raises(TypeError, match="valid env arguments: .*decay"):
        EnvConfig.from_kwargs(decy=0.9)
    assert EnvConfig(max_episode_s=1.0).max_episode_steps == 50


def test_minimum_jerk_starts_and_ends_at_rest():
    s = np.linspace(0, 1, 1001)
    y = minimum_jerk(s)
    assert y[0] == 0 and y[-1] == 1
    v = np.gradient(y, s)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
    assert np.isclose(v.max(), 1.875, atol=1e-3)
    reach = MinimumJerkReach(np.zeros(2), np.array([0.08, 0.0]), 0.5, 0.5)
    path = reach(np.array([0.0, 0.5, 0.75, 1.0, 2.0]))
    np.testing.assert_allclose(path[:, 0], [0, 0, 0.04, 0.08, 0.08])


def _user(mode="feedback", decay=1.0, smoothing_s=0.05, delay_s=0.2):
    filter_config = CursorFilterConfig(smoothing_s=smoothing_s, decay=decay)
    config = EnvConfig(intention=mode, decay=decay, smoothing_s=smoothing_s, visual_delay_s=delay_s)
    user = Intention(config.user(), filter_config)
    user.reset(MinimumJerkReach(np.zeros(2), np.array([0.0, 0.08]), 0.1, 0.5))
    return user, CursorFilter(filter_config)


def _close_the_loop(user, cursor, steps=100, sag=(0.0, 0.0)):
    """A perfect decoder: the cursor filters the user's own velocity; the arm sits at the cursor."""
    sag = np.asarray(sag)
    position, velocities, hands = cursor.reset(), [], []
    for n in range(steps):
        step = user.step(n * BIN_S, follower=position + sag)
        assert step.lookahead.shape == (LOOKAHEAD_BINS, 2)
        velocities.append(step.intended_velocity)
        hands.append(step.hand)
        position = cursor.step(step.intended_velocity)
    return position, np.array(velocities), np.array(hands)


def test_cursor_filter_integrates_smooths_leaks_and_bounds():
    exact = CursorFilter(CursorFilterConfig())
    for _ in range(10):
        position = exact.step([0.1, -0.2])
    np.testing.assert_allclose(position, [0.1 * 10 * BIN_S, -0.2 * 10 * BIN_S])
    smooth = CursorFilter(CursorFilterConfig(smoothing_s=0.1))
    smooth.step([1.0, 0.0])
    alpha = np.exp(-BIN_S / 0.1)
    np.testing.assert_allclose(smooth.velocity, [1.0 - alpha, 0.0])
    leaky = CursorFilter(CursorFilterConfig(decay=0.95))
    leaky.reset([0.08, 0.0])
    np.testing.assert_allclose(leaky.step([0.0, 0.0]), [0.076, 0.0])
    bounded = CursorFilter(CursorFilterConfig(gain=2.0, limit_m=0.05))
    for _ in range(100):
        position = bounded.step([1.0, -1.0])
    np.testing.assert_allclose(position, [0.05, -0.05])
    with pytest.raises(ValueError, match="decay must be in"):
        CursorFilterConfig(decay=0.0)
    with pytest.raises(ValueError, match="smoothing_s"):
        CursorFilterConfig(smoothing_s=-1.0)


def test_the_forward_models_positions_are_the_filters_bits():
    from jenkins_env.filters import advance, advance_positions

    rng = np.random.default_rng(0)
    for config in (
        CursorFilterConfig(smoothing_s=0.1),
        CursorFilterConfig(decay=0.95, limit_m=0.03),
    ):
        start = rng.normal(0.0, 0.02, 2)
        position, smoothed, velocities = start, rng.normal(0.0, 0.3, 2), []
        for command in rng.normal(0.0, 0.5, (12, 2)):
            position, smoothed = advance(config, position, smoothed, command)
            velocities.append(smoothed)
        assert advance_positions(config, start, velocities).tobytes() == position.tobytes()


def test_open_loop_replays_the_reference_exactly():
    user, _ = _user("open_loop")
    step = user.step(0.3, follower=np.array([0.05, 0.05]))
    reference = user.reference(0.3 + np.arange(LOOKAHEAD_BINS + 1) * BIN_S)
    np.testing.assert_allclose(step.lookahead, np.diff(reference, axis=0) / BIN_S, atol=1e-12)
    np.testing.assert_allclose(step.hand, reference[1])  # where the hand is after the bin


def test_the_hand_moves_by_exactly_the_intended_velocity():
    user, cursor = _user()
    _, velocities, hands = _close_the_loop(user, cursor)
    np.testing.assert_allclose(np.diff(hands, axis=0), velocities[1:] * BIN_S, atol=1e-12)


@pytest.mark.parametrize("delay_s", [0.0, 0.2])
def test_feedback_reaches_and_comes_to_rest_on_the_target(delay_s):
    user, cursor = _user(delay_s=delay_s)
    position, velocities, _ = _close_the_loop(user, cursor)
    np.testing.assert_allclose(position, [0.0, 0.08], atol=0.01)
    assert np.abs(velocities[-5:]).max() < 1e-3  # on the target it intends no movement
    # continuing from its current velocity: the hand never jumps between bins
    assert np.abs(np.diff(velocities, axis=0)).max() < 0.05


def test_the_forward_model_compensates_the_visual_delay():
    user, cursor = _user(delay_s=0.2)
    overshoot = []
    position = cursor.reset()
    for n in range(100):
        step = user.step(n * BIN_S, follower=position)
        position = cursor.step(step.intended_velocity)
        overshoot.append(position[1] - 0.08)
    assert max(overshoot) < 0.01  # a user who ignored the delay would swing well past


def test_feedback_corrects_an_error_open_loop_ignores_it():
    off = np.array([0.03, 0.0])
    feedback, _ = _user(delay_s=0.0)
    open_loop, _ = _user("open_loop", delay_s=0.0)
    for n in range(5):
        correcting = feedback.step(1.0 + n * BIN_S, follower=off)
        ignoring = open_loop.step(1.0 + n * BIN_S, follower=off)
    assert correcting.intended_velocity[0] < 0
    np.testing.assert_allclose(ignoring.intended_velocity, 0.0, atol=1e-12)


def test_feedback_absorbs_a_steady_offset_between_cursor_and_arm():
    user, cursor = _user()
    sag = (0.0, -0.004)  # the arm sits 4 mm below the cursor
    position, _, _ = _close_the_loop(user, cursor, steps=150, sag=sag)
    assert (
        np.linalg.norm(position + np.asarray(sag) - [0.0, 0.08]) <= 0.5 * 0.02
    )  # within the dead zone


def test_at_the_edge_of_its_workspace_the_hand_plans_no_push_past_it():
    filter_config = CursorFilterConfig(smoothing_s=0.05)
    config = EnvConfig(smoothing_s=0.05, visual_delay_s=0.0)
    user = Intention(replace(config.user(), hand_limit_m=0.05), filter_config)
    user.reset(MinimumJerkReach(np.zeros(2), np.array([0.0, 0.08]), 0.1, 0.5))  # beyond reach
    stuck = np.zeros(2)  # a follower that never moves: the user keeps wanting to go on
    for n in range(60):
        step = user.step(n * BIN_S, follower=stuck)
        planned = step.hand + np.cumsum(step.lookahead[1:], axis=0) * BIN_S
        assert np.abs(planned).max() <= 0.05 + 1e-12  # the whole look-ahead stays in reach
    assert step.hand[1] == pytest.approx(0.05)
    np.testing.assert_allclose(step.lookahead, 0.0, atol=1e-12)  # pressed at the edge: no movement


def test_under_the_papers_leaky_filter_the_user_pushes_to_hold():
    user, cursor = _user(decay=0.95, smoothing_s=0.0)
    position, velocities, hands = _close_the_loop(user, cursor, steps=60)
    np.testing.assert_allclose(position, [0.0, 0.08], atol=0.01)
    assert velocities[-1][1] > 0.5 * 0.05 * 0.08 / BIN_S  # a steady outward command
    assert hands[-1][1] > 0.1  # so the hand drifts outward while the cursor holds


def test_center_out_phases_and_success_after_hold():
    config = EnvConfig(center_hold_s=0.1, delay_s=(0.1, 0.1), hold_s=0.1, n_targets=4)
    trial = CenterOutTask(config).new_trial(np.random.default_rng(0))
    assert np.isclose(np.linalg.norm(trial.target), config.target_distance_m)
    at_center, at_target = np.zeros(2), trial.target.copy()
    phases = [trial.update(n * BIN_S, at_center).phase for n in range(10)]
    assert phases[:5] == ["center_hold"] * 5 and phases[5:10] == ["delay"] * 5
    assert trial.update(10 * BIN_S, at_center).phase == "reach"
    statuses = [trial.update(n * BIN_S, at_target) for n in range(11, 16)]
    assert [s.phase for s in statuses] == ["target_hold"] * 4 + ["success"]
    assert [s.succeeded_now for s in statuses] == [False] * 4 + [True]
    np.testing.assert_array_equal(statuses[-1].goal, trial.target)


def test_leaving_the_target_restarts_the_hold():
    config = EnvConfig(center_hold_s=0.0, delay_s=(0.0, 0.0), hold_s=0.06)
    trial = CenterOutTask(config).new_trial(np.random.default_rng(1))
    inside, outside = trial.target, trial.target + 0.05
    for n, where in enumerate([inside, inside, outside, inside, inside]):
        assert not trial.update(n * BIN_S, where).success
    assert trial.update(5 * BIN_S, inside).success


def test_circle_path_starts_at_rest_at_the_centre_and_reaches_its_radius():
    path = CirclePath(radius_m=0.06, period_s=4.0, ramp_s=1.0, phase_rad=0.3)
    points = path(np.array([0.0, BIN_S, 1.0, 2.5]))
    assert np.linalg.norm(points[0]) == 0 and np.linalg.norm(points[1]) < 1e-5
    np.testing.assert_allclose(np.linalg.norm(points[2:], axis=1), 0.06)


def test_track_success_is_the_fraction_on_target():
    config = EnvConfig(task="track", track_ramp_s=0.0, hold_s=0.1, track_success_fraction=0.5)
    trial = TrackTask(config).new_trial(np.random.default_rng(2))
    for n in range(10):
        target = trial.path(np.array([n * BIN_S]))[0]
        status = trial.update(n * BIN_S, target if n % 2 == 0 else target + 1.0)
    assert status.phase == "track" and status.success
    assert trial.on_steps == 5 and trial.tracked_steps == 10


def test_reward_is_the_plain_sum_of_named_terms():
    config = EnvConfig()
    terms = reward_terms(config, 0.03, True, np.array([0.3, -0.4], dtype=np.float32))
    assert tuple(terms) == REWARD_TERMS
    assert terms["distance"] == -config.distance_weight * 0.03
    assert terms["success"] == config.success_reward
    assert total_reward(terms) == sum(terms.values())


def test_policies():
    info = {"intended_velocity": np.array([0.1, -0.2])}
    action = OraclePolicy().act(np.zeros(4), info)
    assert action.dtype == np.float32 and np.allclose(action, [0.1, -0.2])
    first = RandomPolicy(seed=3).act(None, info)
    np.testing.assert_array_equal(first, RandomPolicy(seed=3).act(None, info))
    assert np.all(np.abs(first) <= 1.5)
