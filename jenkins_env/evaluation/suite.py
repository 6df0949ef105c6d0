"""Fixed, versioned evaluation suites: named tasks with fixed env settings, seeds and counts.

A suite never changes once released: a change to a task gets a new suite name (``-v2``), so
two reports of the same suite are comparable on any machine. Episode ``k`` of a task is
reset with seed ``task.seed + k``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from jenkins_env.errors import JenkinsError, unknown_name

TASK_KINDS = ("reach", "track")


@dataclass(frozen=True)
class Task:
    """One named task: which env, its settings, the first seed and the number of episodes.

    ``kind`` picks the metrics: ``"reach"`` (fixed target, success/ITR) or ``"track"``
    (moving target, tracking error).
    """

    name: str
    env_id: str
    kind: str
    seed: int
    episodes: int
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in TASK_KINDS:
            raise ValueError(
                f"task {self.name!r}: kind must be one of {TASK_KINDS}, got {self.kind!r}"
            )
        if self.episodes < 1:
            raise ValueError(
                f"task {self.name!r}: episodes must be at least 1, got {self.episodes}"
            )
        object.__setattr__(self, "env_kwargs", dict(sorted(self.env_kwargs.items())))

    def seeds(self) -> list[int]:
        """The reset seed of each episode."""
        return [self.seed + k for k in range(self.episodes)]

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "env_id": self.env_id,
            "kind": self.kind,
            "seed": self.seed,
            "episodes": self.episodes,
            "env_kwargs": dict(self.env_kwargs),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Task:
        return cls(**data)


@dataclass(frozen=True)
class Suite:
    """A named, versioned list of tasks.

    ``encoder_sha256``: the sha256 of the shipped transformer's weights the suite's scores
    were made with; the runner refuses to score a suite whose pinned encoder has changed.
    """

    name: str
    description: str
    tasks: tuple[Task, ...]
    encoder_sha256: str | None = None

    def __post_init__(self):
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"suite {self.name!r} has duplicate task names: {names}")

    def task(self, name: str) -> Task:
        for task in self.tasks:
            if task.name == name:
                return task
        raise unknown_name("task", name, [t.name for t in self.tasks])

    def with_episodes(self, episodes: int) -> Suite:
        """The same suite with every task cut (or extended) to ``episodes`` episodes."""
        return replace(self, tasks=tuple(replace(t, episodes=episodes) for t in self.tasks))

    def with_env_kwargs(self, **env_kwargs) -> Suite:
        """A variant with extra env settings on every task (e.g. ``encoder="analytic"`` in tests).

        Its name gets a ``+key=value`` suffix so its reports are never mistaken for the suite's.
        """
        suffix = "".join(f"+{k}={v}" for k, v in sorted(env_kwargs.items()))
        tasks = tuple(replace(t, env_kwargs={**t.env_kwargs, **env_kwargs}) for t in self.tasks)
        pin = None if "encoder" in env_kwargs else self.encoder_sha256
        return replace(self, name=self.name + suffix, tasks=tasks, encoder_sha256=pin)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "tasks": [t.to_dict() for t in self.tasks],
            "encoder_sha256": self.encoder_sha256,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Suite:
        return cls(
            name=data["name"],
            description=data["description"],
            tasks=tuple(Task.from_dict(t) for t in data["tasks"]),
            encoder_sha256=data.get("encoder_sha256"),
        )


# Everything that decides a score is written out, so a default changed in the env later
# cannot change what a released suite measures.
_FILTER = {"decay": 1.0, "smoothing_s": 0.1, "gain": 1.0, "action_limit": 1.5}
_PAPER_FILTER = {"decay": 0.95, "smoothing_s": 0.0, "gain": 1.0, "action_limit": 1.5}
_USER = {
    "intention": "feedback",
    "visual_delay_s": 0.2,
    "correction_s": 0.3,
    "reaction_time_s": 0.2,
    "movement_s": 0.5,
}
_CENTER_OUT = {
    "encoder": "transformer",
    "n_targets": 8,
    "target_distance_m": 0.08,
    "target_window_m": 0.02,
    "center_hold_s": 0.2,
    "delay_s": [0.2, 0.4],  # a list, as it reads back from a JSON report
    "hold_s": 0.3,
    "max_episode_s": 4.0,
}
_TRACKING = {
    "encoder": "transformer",
    "target_window_m": 0.02,
    "hold_s": 0.3,
    "track_radius_m": 0.08,
    "track_period_s": 4.0,
    "track_ramp_s": 1.0,
    "track_success_fraction": 0.75,
    "max_episode_s": 9.0,
}

_REACH = Task(
    "center-out", "JenkinsReach-v0", "reach", 1000, 100, {**_CENTER_OUT, **_FILTER, **_USER}
)
_REACH_PAPER = Task(
    "center-out-paper-filter",
    "JenkinsReach-v0",
    "reach",
    2000,
    100,
    {**_CENTER_OUT, **_PAPER_FILTER, **_USER},
)
_REACH_OPEN_LOOP = Task(
    "center-out-openloop",
    "JenkinsReach-v0",
    "reach",
    3000,
    64,
    {**_CENTER_OUT, **_FILTER, **_USER, "intention": "open_loop"},
)
_TRACK = Task("pursuit", "JenkinsTrack-v0", "track", 4000, 16, {**_TRACKING, **_FILTER, **_USER})

SHIPPED_ENCODER_SHA256 = "059996aa46190de3d6bb9748f0cf33a790af8ea47254be241d933f2227a7b69e"
"""sha256 of ``models/encoder/weights.pt``, the transformer the v4 suites are scored with."""

SUITES: dict[str, Suite] = {
    suite.name: suite
    for suite in (
        Suite(
            "reach-v4",
            "center-out reaching to 8 targets at 8 cm; exact integration, the user sees late",
            (_REACH,),
            SHIPPED_ENCODER_SHA256,
        ),
        Suite(
            "reach-paper-v4",
            "center-out reaching through the paper's decay filter (decay 0.95, no smoothing)",
            (_REACH_PAPER,),
            SHIPPED_ENCODER_SHA256,
        ),
        Suite(
            "reach-openloop-v4",
            "center-out reaching replayed open loop (the user ignores the follower)",
            (_REACH_OPEN_LOOP,),
            SHIPPED_ENCODER_SHA256,
        ),
        Suite(
            "track-v4",
            "pursuit of a target moving on a circle",
            (_TRACK,),
            SHIPPED_ENCODER_SHA256,
        ),
        Suite(
            "full-v4",
            "every task: center-out (default and paper filter, open loop) and pursuit",
            (_REACH, _REACH_PAPER, _REACH_OPEN_LOOP, _TRACK),
            SHIPPED_ENCODER_SHA256,
        ),
        Suite(
            "quick-v4",
            "a few episodes of center-out reaching and pursuit for continuous integration",
            (replace(_REACH, episodes=8), replace(_TRACK, episodes=2)),
            SHIPPED_ENCODER_SHA256,
        ),
    )
}

DEFAULT_SUITE = "reach-v4"
"""The suite a decoder is scored on unless another is named: center-out, the default filter."""

QUICK_SUITE = "quick-v4"
"""A few episodes of every kind of task, for continuous integration."""

_CLOSED_LOOP_CHANGED = (
    "0.2.0 changed the closed loop (exact integration, the leader as the user's hand, a user "
    "who sees late)"
)
_ENCODER_RETRAINED = (
    "0.2.0 retrained the shipped encoder (sha256 4493caa790b0... -> 51810bf5a751...), so its "
    "scores are not comparable"
)
_HAND_BOUNDED = (
    "0.2.0 keeps the simulated user's plan inside its hand's workspace: at the edge the "
    "encoder no longer sees a push the leader arm cannot make, which the v2 scores decoded as "
    "movement"
)
_SESSION_V4 = (
    "0.2.0 moved the embedded session to generator v4 (units tuned more strongly to "
    "velocity, decodable like real Jenkins) and retrained every shipped model on it "
    "(encoder sha256 51810bf5a751... -> 059996aa4619...)"
)
_FAMILIES = tuple(name.rsplit("-v", 1)[0] for name in SUITES)
"""The current suites' names without their version: reach, reach-paper, ..."""
RETIRED: dict[str, tuple[str, str]] = {
    "reach-v0": ("reach-v4", _CLOSED_LOOP_CHANGED),
    "reach-openloop-v0": ("reach-openloop-v4", _CLOSED_LOOP_CHANGED),
    "track-v0": ("track-v4", _CLOSED_LOOP_CHANGED),
    "full-v0": ("full-v4", _CLOSED_LOOP_CHANGED),
    "quick-v0": ("quick-v4", _CLOSED_LOOP_CHANGED),
    **{f"{name}-v1": (f"{name}-v4", _ENCODER_RETRAINED) for name in _FAMILIES},
    **{f"{name}-v2": (f"{name}-v4", _HAND_BOUNDED) for name in _FAMILIES},
    **{f"{name}-v3": (f"{name}-v4", _SESSION_V4) for name in _FAMILIES},
}
"""Retired suite -> (its successor, why it was retired)."""


def shipped_encoder_sha256() -> str:
    """sha256 of the shipped transformer encoder's weights file (hex)."""
    import hashlib

    from jenkins_env.resources import model_path

    return hashlib.sha256((model_path("encoder") / "weights.pt").read_bytes()).hexdigest()


def check_pins(suite: Suite) -> None:
    """``JenkinsError`` if the shipped encoder is not the one ``suite`` was released with."""
    if suite.encoder_sha256 is None:
        return
    actual = shipped_encoder_sha256()
    if actual != suite.encoder_sha256:
        raise JenkinsError(
            f"suite {suite.name!r} was released with the encoder whose weights have sha256 "
            f"{suite.encoder_sha256[:12]}..., but models/encoder/weights.pt is {actual[:12]}...; "
            "the shipped models changed, so its scores would not be comparable: release a new "
            "suite version, or pass --encoder to score a renamed variant"
        )


def get_suite(suite: str | Suite) -> Suite:
    """The suite called ``suite`` (a :class:`Suite` is returned unchanged)."""
    if isinstance(suite, Suite):
        return suite
    if suite in RETIRED:
        successor, why = RETIRED[suite]
        raise JenkinsError(f"suite {suite!r} was retired: {why}; use {successor!r}")
    if suite not in SUITES:
        raise unknown_name("suite", suite, SUITES)
    return SUITES[suite]
