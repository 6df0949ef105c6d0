"""Named reward terms; the env's reward is exactly ``sum(info["reward_terms"].values())``."""

from __future__ import annotations

import numpy as np

from jenkins_env.envs.config import EnvConfig

REWARD_TERMS = ("distance", "success", "effort")


def reward_terms(
    config: EnvConfig, distance_m: float, succeeded_now: bool, action
) -> dict[str, float]:
    """The weighted terms of one step, in the order of :data:`REWARD_TERMS`.

    ``distance``: ``-distance_weight * |follower - goal|`` (hand m); ``success``:
    ``success_reward`` on the step the task succeeds, else 0; ``effort``:
    ``-effort_weight * |action|^2`` (action in m/s).
    """
    action = np.asarray(action, dtype=float)
    return {
        "distance": -config.distance_weight * float(distance_m),
        "success": config.success_reward if succeeded_now else 0.0,
        "effort": -config.effort_weight * float(action @ action),
    }


def total_reward(terms: dict[str, float]) -> float:
    """The reward: the plain Python sum of the terms in their order."""
    return float(sum(terms.values()))
