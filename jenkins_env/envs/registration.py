"""Registers ``JenkinsReach-v0`` and ``JenkinsTrack-v0`` with Gymnasium (done on import of jenkins_env)."""

from __future__ import annotations

import gymnasium as gym

ENVS = {
    "JenkinsReach-v0": (
        "jenkins_env.envs.reach:JenkinsReachEnv",
        "jenkins_env.envs.vector:JenkinsVectorEnv",
    ),
    "JenkinsTrack-v0": (
        "jenkins_env.envs.track:JenkinsTrackEnv",
        "jenkins_env.envs.track:track_vector_env",
    ),
}


def register_envs() -> None:
    """Register both envs (idempotent). The envs truncate themselves (``max_episode_s``)."""
    for env_id, (entry_point, vector_entry_point) in ENVS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                vector_entry_point=vector_entry_point,
            )


register_envs()
