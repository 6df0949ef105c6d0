"""The result of one evaluation: per-task summaries, every episode, failures; JSON and diffs."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jenkins_env.errors import JenkinsError
from jenkins_env.jsonable import to_jsonable

REPORT_FORMAT = 1

HIGHER_IS_BETTER = frozenset(
    {
        "success_rate",
        "path_efficiency",
        "itr_bits_per_s",
        "decoded_velocity_r2",
        "time_on_target",
        "mean_return",
    }
)
"""Summary metrics where a larger value is better; every other one is better smaller."""

LOWER_IS_BETTER = frozenset(
    {
        "time_to_target_s",
        "dial_in_time_s",
        "acquisition_time_s",
        "orbit_count",
        "tracking_error_m",
        "failed_episodes",
    }
)

HEADLINE = ("success_rate", "itr_bits_per_s", "decoded_velocity_r2")
"""The numbers a leaderboard and a CI check look at first."""


@dataclass
class Episode:
    """One episode: where it came from, its metrics, and the decoder failure that ended it."""

    task: str
    index: int
    seed: int
    steps: int
    metrics: dict[str, float] = field(default_factory=dict)
    error: str | None = None
    error_step: int | None = None

    @property
    def failed(self) -> bool:
        return self.error is not None

    def describe_failure(self) -> str:
        return f"{self.task} episode {self.index} (seed {self.seed}) step {self.error_step}: {self.error}"


@dataclass
class Change:
    """A summary metric that moved between two reports."""

    task: str
    metric: str
    previous: float
    current: float

    def __str__(self) -> str:
        return f"{self.task} {self.metric}: {self.previous:.4g} -> {self.current:.4g}"


def _is_worse(metric: str, previous: float, current: float, tolerance: float) -> bool:
    if math.isnan(previous):
        return False
    if math.isnan(current):
        return True
    if metric in HIGHER_IS_BETTER:
        return current < previous - tolerance
    if metric in LOWER_IS_BETTER:
        return current > previous + tolerance
    return False


def _floats(values: dict[str, Any]) -> dict[str, float]:
    return {k: math.nan if v is None else float(v) for k, v in values.items()}


@dataclass(eq=False)
class Report:
    """Scores of one decoder on one suite.

    ``summary[task][metric]`` holds the task-level numbers (see
    :mod:`jenkins_env.evaluation.metrics` for the definitions); ``episodes`` every episode;
    ``encoders[task]`` the encoder that actually ran (its card's kind and source).
    Two reports are equal when their JSON is identical.
    """

    suite: dict[str, Any]
    decoder: str
    package_version: str
    summary: dict[str, dict[str, float]]
    episodes: list[Episode]
    encoders: dict[str, str] = field(default_factory=dict)
    format: int = REPORT_FORMAT

    @property
    def suite_name(self) -> str:
        return self.suite["name"]

    @property
    def failures(self) -> list[Episode]:
        """Episodes that a decoder error (exception, NaN, wrong shape) cut short."""
        return [e for e in self.episodes if e.failed]

    def metric(self, name: str, task: str | None = None) -> float:
        """A summary metric of ``task`` (default: the episode-weighted mean over the tasks)."""
        if task is not None:
            return self.summary[task].get(name, math.nan)
        weighted = [
            (self.summary[t["name"]][name], t["episodes"])
            for t in self.suite["tasks"]
            if not math.isnan(self.summary[t["name"]].get(name, math.nan))
        ]
        total = sum(n for _, n in weighted)
        return sum(v * n for v, n in weighted) / total if total else math.nan

    def headline(self) -> dict[str, float]:
        """Success rate, ITR and decoded-velocity R² averaged over the suite's tasks."""
        return {name: self.metric(name) for name in HEADLINE}

    def compare(self, previous: Report, tolerance: float = 0.0) -> list[Change]:
        """The summary metrics that got worse than in ``previous`` by more than ``tolerance``."""
        if previous.suite != self.suite:
            raise JenkinsError(
                f"cannot compare a report of suite {self.suite_name!r} with one of "
                f"{previous.suite_name!r} (or of a different version of it); "
                "re-run the baseline on the same suite and episode count"
            )
        if previous.encoders and self.encoders and previous.encoders != self.encoders:
            raise JenkinsError(
                f"the baseline ran on encoders {previous.encoders} but this run on "
                f"{self.encoders}; re-run the baseline with the same encoder"
            )
        worse = []
        for task, metrics in self.summary.items():
            for metric, current in metrics.items():
                before = previous.summary.get(task, {}).get(metric, math.nan)
                if _is_worse(metric, before, current, tolerance):
                    worse.append(Change(task, metric, before, current))
        return worse

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(
            {
                "format": self.format,
                "suite": self.suite,
                "decoder": self.decoder,
                "package_version": self.package_version,
                "summary": self.summary,
                "encoders": self.encoders,
                "episodes": [e.__dict__ for e in self.episodes],
            }
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, indent=1)

    def __eq__(self, other) -> bool:
        return isinstance(other, Report) and self.to_json() == other.to_json()

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_json() + "\n")
        return path

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Report:
        if data.get("format") != REPORT_FORMAT:
            raise JenkinsError(
                f"report format {data.get('format')!r} is not {REPORT_FORMAT}; "
                "re-run `jenkins eval env` with this version to make a new baseline"
            )
        episodes = [Episode(**{**e, "metrics": _floats(e["metrics"])}) for e in data["episodes"]]
        return cls(
            suite=data["suite"],
            decoder=data["decoder"],
            package_version=data["package_version"],
            summary={task: _floats(m) for task, m in data["summary"].items()},
            episodes=episodes,
            encoders=data.get("encoders", {}),
        )

    @classmethod
    def load(cls, path) -> Report:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise JenkinsError(
                f"no report at {path}; write one with `jenkins eval env --json`"
            ) from None
        except json.JSONDecodeError as exc:
            raise JenkinsError(f"{path} is not a JSON report ({exc})") from exc
        if not isinstance(data, dict) or "summary" not in data or "suite" not in data:
            raise JenkinsError(f"{path} is not a jenkins-env evaluation report")
        return cls.from_dict(data)
