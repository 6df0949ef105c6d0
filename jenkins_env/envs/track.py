"""``JenkinsTrack-v0``: pursuit of a target moving on a circle, the paper's "drawing circles"."""

from __future__ import annotations

from jenkins_env.envs.config import TRACK_DEFAULTS
from jenkins_env.envs.reach import JenkinsReachEnv


class JenkinsTrackEnv(JenkinsReachEnv):
    r"""
    ## Description
    The same loop as ``JenkinsReach-v0`` (observation, action, filter, arms, intention, info and
    reward terms are identical; see its documentation) with a pursuit task: the target moves
    on a circle of ``track_radius_m`` about the centre, once per ``track_period_s``, from a
    random phase in a random sense. Its radius grows from zero along a minimum-jerk profile
    over ``track_ramp_s``, so the path starts at the centre, at rest, and is smooth. The
    simulated user's reference is the target's path itself (a predictable target is pursued
    without reaction lag); with ``intention="feedback"`` it corrects the error it predicts
    (from the follower seen ``visual_delay_s`` late) over ``correction_s``.

    ## Rewards
    As ``JenkinsReach-v0``, with the goal the moving target at every step; the *success* term
    pays ``success_reward`` on the step the success criterion below first holds.

    ## Episode End
    ### Termination
    Never: the target keeps moving.
    ### Truncation
    After ``max_episode_s`` (default 9 s: the ramp and two circles).

    ``info["success"]`` / ``info["is_success"]`` say whether, after the ramp and at least
    ``hold_s`` of tracking, the follower has been within ``target_window_m`` of the target for
    at least ``track_success_fraction`` of the steps; at truncation it judges the episode.
    ``info["phase"]`` is ``ramp`` then ``track``; ``info["target_index"]`` is -1.

    ## Arguments
    Every argument of ``JenkinsReach-v0``, plus:

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``track_radius_m`` | float | 0.08 | circle radius (hand m) |
    | ``track_period_s`` | float | 4.0 | time per circle (s) |
    | ``track_ramp_s`` | float | 1.0 | spiral-out from the centre (s) |
    | ``track_success_fraction`` | float | 0.75 | share of steps on target for success |
    | ``max_episode_s`` | float | 9.0 | truncation time (s) |

    ## Version History
    * v0 (0.2.0, third change): as ``JenkinsReach-v0``, the encoder is retrained on the
      generator v4 session; scored by ``track-v4``.
    * v0 (0.2.0, second change): as ``JenkinsReach-v0``, the user's plan stays inside its
      hand's workspace; scored by ``track-v3``.
    * v0 (0.2.0): the closed loop of ``JenkinsReach-v0`` 0.2.0 (cursor filter with exact
      integration and smoothing, the leader as the user's hand, a user who sees late, the
      retrained encoder); scored by ``track-v2``.
    * v0 (0.1.0): initial release.
    """

    def __init__(self, **kwargs):
        super().__init__(**{**TRACK_DEFAULTS, **kwargs})


def track_vector_env(num_envs: int = 1, **kwargs):
    """The vector entry point of ``JenkinsTrack-v0``."""
    from jenkins_env.envs.vector import JenkinsVectorEnv

    return JenkinsVectorEnv(num_envs, **{**TRACK_DEFAULTS, **kwargs})
