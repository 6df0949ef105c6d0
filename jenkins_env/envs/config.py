"""The env's one validated configuration: every ``gym.make`` keyword is a field here.

Units: seconds, metres and m/s in *hand space* (the monkey's hand in the data's frame,
origin at the centre target); ``jenkins_env.reach_plane`` maps hand space to the robot.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from jenkins_env.constants import BIN_S
from jenkins_env.envs.intention import INTENTIONS, UserConfig
from jenkins_env.errors import unknown_name
from jenkins_env.filters import CursorFilterConfig
from jenkins_env.hw.control_table import DEFAULT_BAUDRATE

TASKS = ("center_out", "track")
BACKENDS = ("sim", "hardware")
RENDER_MODES = ("rgb_array",)
ENCODER_NAMES = ("transformer", "analytic", "generator")

TRACK_DEFAULTS = {"task": "track", "max_episode_s": 9.0}
"""What ``JenkinsTrack-v0`` changes from ``JenkinsReach-v0``'s defaults."""

HOLD_DEADZONE_FRACTION = 0.5
"""The user is "on the target" (intends no correction) within this share of the window."""


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of ``JenkinsReach-v0`` / ``JenkinsTrack-v0`` (see the env docstring)."""

    task: str = "center_out"
    encoder: str = "transformer"
    intention: str = "feedback"
    backend: str = "sim"
    render_mode: str | None = None
    seed: int | None = None
    obs_window: int | None = None
    # cursor filter (jenkins_env.filters): exact integration of a lightly smoothed velocity
    decay: float = 1.0
    smoothing_s: float = 0.1
    gain: float = 1.0
    action_limit: float = 1.5
    max_episode_s: float = 4.0
    # centre-out task
    n_targets: int = 8
    target_distance_m: float = 0.08
    target_window_m: float = 0.02
    center_hold_s: float = 0.2
    delay_s: tuple[float, float] = (0.2, 0.4)
    hold_s: float = 0.3
    # tracking task (a circle traced at constant speed after a smooth spiral-out)
    track_radius_m: float = 0.08
    track_period_s: float = 4.0
    track_ramp_s: float = 1.0
    track_success_fraction: float = 0.75
    # simulated user
    reaction_time_s: float = 0.2
    movement_s: float = 0.5
    visual_delay_s: float = 0.2
    correction_s: float = 0.3
    # reward weights
    distance_weight: float = 10.0
    success_reward: float = 10.0
    effort_weight: float = 0.01
    # hardware backend
    follower_port: str | None = None
    leader_port: str | None = None
    follower_calibration: str | None = None
    leader_calibration: str | None = None
    latency_ms: float = 16.0
    baudrate: int = DEFAULT_BAUDRATE

    def __post_init__(self):
        _choice("task", self.task, TASKS)
        _choice("intention", self.intention, INTENTIONS)
        _choice("backend", self.backend, BACKENDS)
        if self.render_mode is not None:
            _choice("render_mode", self.render_mode, RENDER_MODES)
        if not isinstance(self.encoder, (str, Path)) or not str(self.encoder):
            raise ValueError(
                f"encoder must be one of {', '.join(ENCODER_NAMES)} or a checkpoint folder, "
                f"got {self.encoder!r}"
            )
        object.__setattr__(self, "encoder", str(self.encoder))
        if self.seed is not None and (not isinstance(self.seed, int) or self.seed < 0):
            raise ValueError(f"seed must be a non-negative int or None, got {self.seed!r}")
        if self.obs_window is not None and (
            not isinstance(self.obs_window, int) or self.obs_window < 1
        ):
            raise ValueError(
                f"obs_window must be None (current bin only) or a positive int, got {self.obs_window!r}"
            )
        if not isinstance(self.n_targets, int) or self.n_targets < 1:
            raise ValueError(f"n_targets must be a positive int, got {self.n_targets!r}")
        self.cursor_filter()  # validates decay, smoothing_s, gain
        for name in (
            "action_limit",
            "max_episode_s",
            "target_distance_m",
            "target_window_m",
            "track_radius_m",
            "track_period_s",
            "movement_s",
            "correction_s",
            "latency_ms",
            "baudrate",
        ):
            _positive(name, getattr(self, name))
        for name in (
            "center_hold_s",
            "hold_s",
            "track_ramp_s",
            "reaction_time_s",
            "visual_delay_s",
            "distance_weight",
            "success_reward",
            "effort_weight",
        ):
            _non_negative(name, getattr(self, name))
        delay = tuple(float(d) for d in self.delay_s)
        if len(delay) != 2 or not 0.0 <= delay[0] <= delay[1] or not all(map(math.isfinite, delay)):
            raise ValueError(
                f"delay_s must be (min, max) seconds with 0 <= min <= max, got {self.delay_s!r}"
            )
        object.__setattr__(self, "delay_s", delay)
        if not 0.0 < self.track_success_fraction <= 1.0:
            raise ValueError(
                f"track_success_fraction must be in (0, 1], got {self.track_success_fraction}"
            )
        if self.max_episode_steps < 2:
            raise ValueError(f"max_episode_s must cover at least two {BIN_S} s steps")
        if self.backend == "hardware" and self.render_mode is not None:
            raise ValueError(
                "render_mode='rgb_array' needs backend='sim'; the hardware has no camera"
            )
        if self.backend == "hardware" and self.follower_port is None:
            raise ValueError(
                "backend='hardware' needs follower_port (e.g. '/dev/ttyUSB0'); find it with `jenkins hw scan`"
            )
        if self.intention == "live" and (self.backend != "hardware" or self.leader_port is None):
            raise ValueError(
                "intention='live' reads the user's hand from the real leader arm: it needs "
                "backend='hardware' and leader_port (e.g. '/dev/ttyUSB1'); the simulated users "
                "are 'feedback' and 'open_loop'"
            )

    def cursor_filter(self, limit_m: float = math.inf) -> CursorFilterConfig:
        """The cursor filter's settings, the cursor bounded to ``+-limit_m`` (hand m)."""
        return CursorFilterConfig(
            smoothing_s=self.smoothing_s, gain=self.gain, decay=self.decay, limit_m=limit_m
        )

    def user(self, limit_m: float = math.inf) -> UserConfig:
        """The simulated user's settings, its hand bounded to ``+-limit_m`` (hand m)."""
        return UserConfig(
            mode=self.intention,
            visual_delay_s=self.visual_delay_s,
            correction_s=self.correction_s,
            deadzone_m=HOLD_DEADZONE_FRACTION * self.target_window_m,
            velocity_limit=self.action_limit,
            hand_limit_m=limit_m,
        )

    @property
    def max_episode_steps(self) -> int:
        """Steps before the episode is truncated."""
        return int(round(self.max_episode_s / BIN_S))

    @classmethod
    def from_kwargs(cls, **kwargs) -> EnvConfig:
        """Build from ``gym.make`` keywords; an unknown keyword gets a message listing the valid ones."""
        valid = {f.name for f in fields(cls)}
        for key in kwargs:
            if key not in valid:
                raise TypeError(unknown_name("env argument", key, valid).args[0])
        return cls(**kwargs)

    def to_dict(self) -> dict:
        return asdict(self)


def _choice(name: str, value, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, valid))}, got {value!r}")


def _positive(name: str, value) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
