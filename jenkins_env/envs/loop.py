"""One closed loop without the encoder: task, simulated user, cursor filter, arms, reward, info.

:class:`ClosedLoop` is shared by the Gymnasium env, the vector env and the dm_env adapter;
they add the encoder (one batched call for many loops) and the observation window. Each
step takes the decoded velocity, returns the look-ahead of intended velocities for the
encoder's next bin, the reward and the info dict documented on
:class:`jenkins_env.envs.reach.JenkinsReachEnv`.
"""

from __future__ import annotations

import math

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.intention import IntentionStep, make_user
from jenkins_env.envs.reward import REWARD_TERMS, reward_terms, total_reward
from jenkins_env.envs.task import TaskStatus, make_task, path_trial
from jenkins_env.filters import CursorFilter


def as_hand_velocity(value) -> np.ndarray:
    """``value`` as a finite float64 (2,) hand velocity (m/s), or ``ValueError`` saying why.

    The one check of an action on its way into the loop (the env's, and the evaluation
    runner's on a decoder's output).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"must be 2 numbers (hand vx, vy in m/s), got {type(value).__name__} {value!r}"
        ) from exc
    if array.shape != (2,):
        raise ValueError(f"must have shape (2,) (hand vx, vy in m/s), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"must be finite (hand m/s), got non-finite {array.tolist()}")
    return array


def check_action(action, limit: float) -> np.ndarray:
    """``action`` as a float64 (2,) hand velocity clipped to ``+-limit``, or ``ValueError``.

    Finite values outside ``+-limit`` are clipped (as the Box space promises they are bounded).
    """
    try:
        return np.minimum(np.maximum(as_hand_velocity(action), -limit), limit)  # np.clip
    except ValueError as exc:
        raise ValueError(f"action {exc}") from None


class ClosedLoop:
    """The env's dynamics for one episode at a time; the caller owns the generator and encoder."""

    def __init__(self, config: EnvConfig, plant=None):
        self.config = config
        self.task = make_task(config)
        self.plant = plant if plant is not None else make_plant(config)
        self.cursor_limit_m = self.plant.cursor_limit_m
        filter_config = config.cursor_filter(self.cursor_limit_m)
        self.cursor_filter = CursorFilter(filter_config)
        self.intention = make_user(config.user(self.cursor_limit_m), filter_config)
        self.trial = None
        self.max_steps = config.max_episode_steps
        self.n = 0
        self._intent: IntentionStep | None = None
        self._states = None
        self._action = np.zeros(2)

    def reset(
        self, rng: np.random.Generator, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        """A new trial from ``rng``; the look-ahead (40, 2) of the first bin and the info.

        ``options``: ``{"path": callable, "duration_s": float}`` follows the given hand-space
        path (times s -> points m) for this episode instead of the task's trial, and
        truncates it after ``duration_s`` (default ``max_episode_s``; ``math.inf``: never).
        """
        c = self.config
        options = dict(options or {})
        unknown = set(options) - {"path", "duration_s"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; valid: duration_s, path")
        self.max_steps = c.max_episode_steps
        if "duration_s" in options:
            duration_s = float(options["duration_s"])
            self.max_steps = (
                math.inf if duration_s == math.inf else max(1, int(round(duration_s / BIN_S)))
            )
        if "path" in options:
            self.trial = path_trial(c, options["path"])
        else:
            self.trial = self.task.new_trial(rng)
        self.n = 0
        self._action = np.zeros(2)
        cursor = self.cursor_filter.reset()
        self._states = self.plant.reset()
        self.intention.reset(self.trial.reference(c.reaction_time_s, c.movement_s))
        status = self.trial.update(0.0, self._states["follower"].hand)
        info = self._advance(cursor, status, self._states["leader"].hand, None)
        return self._intent.lookahead.copy(), info

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply the decoded velocity ``action`` (hand m/s) for one 20 ms bin."""
        if self.trial is None:
            raise RuntimeError("call reset() before step()")
        action = check_action(action, self.config.action_limit)
        self._action = action
        cursor = self.cursor_filter.step(action)
        leader_before = self._states["leader"].hand
        commands = {"follower": cursor, "leader": self._intent.hand}
        self._states = self.plant.step(commands)
        self.n += 1
        follower = self._states["follower"].hand
        status = self.trial.update(self.n * BIN_S, follower)
        terms = reward_terms(
            self.config, np.linalg.norm(follower - status.goal), status.succeeded_now, action
        )
        reward = total_reward(terms)
        terminated = bool(status.success and self.trial.terminates_on_success)
        truncated = bool(not terminated and self.n >= self.max_steps)
        info = self._advance(cursor, status, leader_before, terms)
        return self._intent.lookahead.copy(), reward, terminated, truncated, info

    def render(self) -> np.ndarray:
        return self.plant.render()

    def close(self) -> None:
        self.plant.close()

    def _advance(self, cursor, status: TaskStatus, leader_before, terms) -> dict:
        """Plan the next bin and assemble the info of the state just reached."""
        t_s = self.n * BIN_S
        follower, leader = self._states["follower"], self._states["leader"]
        self._intent = self.intention.step(t_s, follower.hand, leader.hand)
        target = self.trial.target if self.trial.target_visible(t_s) else np.zeros(2)
        target_world = self.plant.show_target(target)
        return {
            "t": t_s,
            "step": self.n,
            "phase": status.phase,
            "intended_velocity": self._intent.intended_velocity,
            "leader_velocity": (leader.hand - leader_before) / BIN_S,
            "action": self._action.copy(),
            "cursor": np.asarray(cursor, dtype=float).copy(),
            "seen_follower": self._intent.seen_follower,
            "predicted_cursor": self._intent.predicted_cursor,
            "target": np.asarray(target, dtype=float).copy(),
            "target_world": target_world,
            "target_index": int(getattr(self.trial, "target_index", -1)),
            "goal": status.goal,
            "follower_ee": follower.hand.copy(),
            "follower_ee_world": follower.world.copy(),
            "leader_ee": leader.hand.copy(),
            "leader_ee_world": leader.world.copy(),
            "follower_q": follower.q.copy(),
            "leader_q": leader.q.copy(),
            "ik_residual_m": follower.ik_residual_m,
            "on_target": status.on_target,
            "success": status.success,
            "is_success": status.success,
            "reward_terms": dict(terms) if terms is not None else dict.fromkeys(REWARD_TERMS, 0.0),
        }


def make_plant(config: EnvConfig):
    from jenkins_env.envs.plant import HardwarePlant, SimPlant

    if config.backend == "sim":
        return SimPlant()
    return HardwarePlant(
        config.follower_port,
        config.leader_port,
        config.follower_calibration,
        config.leader_calibration,
        config.latency_ms,
        config.baudrate,
    )
