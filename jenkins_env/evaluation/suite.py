"""Fixed, versioned evaluation suites: named tasks with fixed env settings, seeds and counts.

A suite never changes once released: a change to a task gets a new suite name (``-v1``), so
two reports of the same suite are comparable on any machine. Episode ``k`` of a task is
reset with seed ``task.seed + k``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from jenkins_env.errors import unknown_name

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
    """A named, versioned list of tasks."""

    name: str
    description: str
    tasks: tuple[Task, ...]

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
        return replace(self, name=self.name + suffix, tasks=tasks)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "tasks": [t.to_dict() for t in self.tasks],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Suite:
        return cls(
            name=data["name"],
            description=data["description"],
            tasks=tuple(Task.from_dict(t) for t in data["tasks"]),
        )


_REACH_FEEDBACK = Task(
    name="center-out",
    env_id="JenkinsReach-v0",
    kind="reach",
    seed=1000,
    episodes=64,
    env_kwargs={"intention": "feedback"},
)
_REACH_OPEN_LOOP = Task(
    name="center-out-openloop",
    env_id="JenkinsReach-v0",
    kind="reach",
    seed=2000,
    episodes=64,
    env_kwargs={"intention": "open_loop"},
)
_TRACK = Task(
    name="pursuit",
    env_id="JenkinsTrack-v0",
    kind="track",
    seed=3000,
    episodes=16,
    env_kwargs={},
)

SUITES: dict[str, Suite] = {
    suite.name: suite
    for suite in (
        Suite(
            "reach-v0",
            "center-out reaching to 8 targets, the intention re-planning from the follower",
            (_REACH_FEEDBACK,),
        ),
        Suite(
            "reach-openloop-v0",
            "center-out reaching, the intention following its own plan (the paper's replay)",
            (_REACH_OPEN_LOOP,),
        ),
        Suite("track-v0", "pursuit of a smoothly moving target", (_TRACK,)),
        Suite(
            "full-v0",
            "every task: feedback and open-loop center-out reaching, and pursuit",
            (_REACH_FEEDBACK, _REACH_OPEN_LOOP, _TRACK),
        ),
        Suite(
            "quick-v0",
            "a few episodes of feedback reaching and pursuit for continuous integration",
            (replace(_REACH_FEEDBACK, episodes=8), replace(_TRACK, episodes=2)),
        ),
    )
}


def get_suite(suite: str | Suite) -> Suite:
    """The suite called ``suite`` (a :class:`Suite` is returned unchanged)."""
    if isinstance(suite, Suite):
        return suite
    if suite not in SUITES:
        raise unknown_name("suite", suite, SUITES)
    return SUITES[suite]
