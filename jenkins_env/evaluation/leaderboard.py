"""The leaderboard: every shipped baseline scored on one suite, as a markdown table and plots.

``run_leaderboard(out)`` writes into ``out``: ``leaderboard.md`` (the README table and the
command that regenerates it), ``<decoder>.json`` (each full report) and
``reaches_<decoder>.png`` (the follower's paths of every episode of the suite's first task).
A baseline whose model is not shipped gets a row saying so instead of numbers.
"""

from __future__ import annotations

import math
import textwrap
import time
from pathlib import Path

import numpy as np

from jenkins_env.constants import SHIPPED_DECODERS
from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation.runner import DEFAULT_NUM_ENVS, run_suite
from jenkins_env.evaluation.suite import DEFAULT_SUITE, Suite, get_suite

BASELINES = ("oracle", *SHIPPED_DECODERS, "ppo", "random")

COLUMNS = (
    ("success_rate", "success", "{:.0%}"),
    ("itr_bits_per_s", "ITR (bits/s)", "{:.2f}"),
    ("decoded_velocity_r2", "velocity R²", "{:.2f}"),
    ("time_to_target_s", "time to target (s)", "{:.2f}"),
    ("dial_in_time_s", "dial-in (s)", "{:.2f}"),
    ("path_efficiency", "path efficiency", "{:.2f}"),
    ("orbit_count", "orbits", "{:.2f}"),
    ("tracking_error_m", "tracking error (cm)", "{:.1f}"),
    ("mean_return", "return", "{:.1f}"),
)


def _cell(value: float, fmt: str, key: str) -> str:
    if value is None or math.isnan(value):
        return "–"
    return fmt.format(value * 100 if key == "tracking_error_m" else value)


def markdown_table(rows: list[tuple[str, dict | str]], tasks: list[str]) -> str:
    """One table per task: a row per decoder (its summary, or why it is missing)."""
    lines = []
    for task in tasks:
        present = [
            (key, title, fmt)
            for key, title, fmt in COLUMNS
            if any(isinstance(r, dict) and key in r.get(task, {}) for _, r in rows)
        ]
        lines += [f"**{task}**", ""]
        lines.append("| decoder | " + " | ".join(title for _, title, _ in present) + " |")
        lines.append("|---|" + "---|" * len(present))
        for name, result in rows:
            if isinstance(result, str):
                lines.append(f"| {name} | " + f"not available: {result} |")
                continue
            summary = result[task]
            cells = [_cell(summary.get(key, math.nan), fmt, key) for key, _, fmt in present]
            failed = int(summary.get("failed_episodes", 0))
            label = f"{name} ({failed} failed episodes)" if failed else name
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def metric_definitions() -> str:
    """The metric definitions of :mod:`jenkins_env.evaluation.metrics`, as markdown."""
    from jenkins_env.evaluation import metrics

    doc = metrics.__doc__
    return (
        "Metrics (from `jenkins_env.evaluation.metrics`; the cursor is the follower's end "
        "effector in hand space, the radius the env's `target_window_m`, the hold its "
        "`hold_s`; episodes a decoder error cut short count as failures in the success rate "
        "and are left out of the other metrics):\n\n" + doc[doc.index("- **") :]
    )


def plot_reaches(traces, task, title: str, path: Path, radius_m: float) -> None:
    """The follower's hand-space path of every episode of ``task``, coloured by target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(5, 5), dpi=100)
    colours = plt.get_cmap("hsv")
    targets = []
    for trace in (t for t in traces if t.task == task.name):
        target = trace.target[-1]
        angle = (math.atan2(target[1], target[0]) % (2 * math.pi)) / (2 * math.pi)
        colour = colours(angle) if task.kind == "reach" else "tab:blue"
        axes.plot(*(100 * trace.follower.T), color=colour, lw=0.8, alpha=0.8)
        if task.kind == "reach":
            targets.append(target)
        else:
            axes.plot(*(100 * trace.target.T), color="0.6", lw=0.8, ls="--")
    for target in {tuple(np.round(t, 6)) for t in targets} | {(0.0, 0.0)}:
        axes.add_patch(
            plt.Circle((100 * target[0], 100 * target[1]), 100 * radius_m, fill=False, color="0.3")
        )
    axes.set_aspect("equal")
    axes.set_xlim(-14, 14)
    axes.set_ylim(-14, 14)
    axes.set_xlabel("hand x (cm)")
    axes.set_ylabel("hand y (cm)")
    axes.set_title(title, fontsize=10)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def regenerate_command(suite_name: str, out, episodes: int | None = None) -> str:
    """The ``jenkins eval env`` line that rebuilds a leaderboard: a suite variant's ``+key=value``
    suffixes (:meth:`Suite.with_env_kwargs`) become the flags that made them (``--encoder``)."""
    base, *overrides = suite_name.split("+")
    flags = "".join(f" --{key} {value}" for key, value in (o.split("=", 1) for o in overrides))
    command = f"OMP_NUM_THREADS=1 jenkins eval env --leaderboard --suite {base}{flags} --out {out}"
    return command if episodes is None else f"{command} --episodes {episodes}"


def run_leaderboard(
    out,
    *,
    suite: str | Suite = DEFAULT_SUITE,
    episodes: int | None = None,
    decoders=BASELINES,
    num_envs: int = DEFAULT_NUM_ENVS,
    progress: bool = False,
) -> dict:
    """Score ``decoders`` on ``suite`` and write the table, reports and plots into ``out``."""
    from jenkins_env.envs.config import EnvConfig

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    suite = get_suite(suite)
    if episodes is not None:
        suite = suite.with_episodes(episodes)
    first = suite.tasks[0]
    radius = EnvConfig.from_kwargs(**first.env_kwargs).target_window_m
    rows, files, seconds, encoders = [], [], {}, {}
    for name in decoders:
        started = time.perf_counter()
        try:
            report, traces, _ = run_suite(name, suite, num_envs=num_envs, progress=progress)
        except JenkinsError as error:  # e.g. a baseline whose model is not shipped
            reason = str(error).split(";")[0].replace(f"{Path.cwd()}/", "")
            rows.append((name, reason))
            continue
        seconds[name] = time.perf_counter() - started
        rows.append((name, report.summary))
        encoders.update(report.encoders)
        files.append(str(report.save(out / f"{name}.json")))
        headline = report.summary[first.name]
        score = (
            f"{headline['success_rate']:.0%} success, {headline['itr_bits_per_s']:.2f} bits/s"
            if first.kind == "reach"
            else f"{100 * headline['tracking_error_m']:.1f} cm error"
        )
        # A variant's longer name (full-v4+encoder=...) would run off the figure.
        title = f"{name}\n" + textwrap.fill(f"{suite.name} / {first.name}: {score}", 55)
        figure = out / f"reaches_{name}.png"
        plot_reaches(traces, first, title, figure, radius)
        files.append(str(figure))
    command = regenerate_command(suite.name, out, episodes)
    table = markdown_table(rows, [t.name for t in suite.tasks])
    episodes_note = ", ".join(f"{t.name}: {t.episodes} episodes" for t in suite.tasks)
    ran_on = ", ".join(f"{task}: `{kind}`" for task, kind in encoders.items())
    text = (
        f"Closed-loop leaderboard on `{suite.name}` ({episodes_note}; encoder {ran_on}); "
        f"regenerate with\n\n```\n{command}\n```\n\n{table}\n{metric_definitions()}"
    )
    (out / "leaderboard.md").write_text(text)
    files.append(str(out / "leaderboard.md"))
    return {"suite": suite.name, "table": table, "files": files, "seconds": seconds}
