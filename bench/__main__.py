"""Run every ``bench/bench_*.py`` module after measuring the Reacher-v5 anchor.

The headline figures (the ``table`` of the output: env steps, vector env, teleop tick,
encoder step) are each the median of ``--repeats`` repetitions, every repetition giving
its ratio to Reacher-v5 measured right before it, in the same process.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from jenkins_env.commands.output import add_json_flag, emit, fail  # noqa: E402
from jenkins_env.errors import unknown_name  # noqa: E402

TABLE_FROM = ("env", "hw", "encoder")
"""Benchmarks whose ``table`` rows make the summary table, in this order."""


@dataclass(frozen=True)
class BenchContext:
    """What every benchmark's ``run(ctx)`` gets: ``measure_anchor()`` re-measures Reacher-v5."""

    quick: bool
    anchor_steps_per_s: float
    repeats: int
    measure_anchor: Callable[[], float]


def benchmark_names() -> list[str]:
    """Names of the ``bench_<name>`` modules in this folder (``sim``, ...)."""
    folder = os.path.dirname(__file__)
    return sorted(
        info.name.removeprefix("bench_")
        for info in pkgutil.iter_modules([folder])
        if info.name.startswith("bench_")
    )


def measure_anchor(quick: bool, blocks: int = 5) -> dict[str, float]:
    """Gymnasium ``Reacher-v5`` env steps per second with random actions, this process.

    The fastest of ``blocks`` equal blocks counts, so a busy machine disturbs it less.
    """
    import gymnasium as gym

    env = gym.make("Reacher-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    steps = 400 if quick else 4_000
    fastest = float("inf")
    for _ in range(blocks):
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        fastest = min(fastest, time.perf_counter() - start)
    env.close()
    return {"reacher_v5_steps_per_s": steps / fastest, "steps_per_block": steps, "blocks": blocks}


def main(argv: list[str] | None = None, prog: str = "python -m bench") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--only", metavar="NAME", help="run one benchmark (e.g. sim)")
    parser.add_argument(
        "--repeats", type=int, default=3, help="repetitions of each headline figure (median)"
    )
    add_json_flag(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    names = benchmark_names()
    if args.only is not None:
        if args.only not in names:
            return fail(str(unknown_name("benchmark", args.only, names).args[0]), args.json)
        names = [args.only]
    if args.repeats < 1:
        return fail(f"--repeats must be at least 1, got {args.repeats}", args.json)
    anchor = measure_anchor(args.quick)
    ctx = BenchContext(
        quick=args.quick,
        anchor_steps_per_s=anchor["reacher_v5_steps_per_s"],
        repeats=args.repeats,
        measure_anchor=lambda: measure_anchor(args.quick, blocks=3)["reacher_v5_steps_per_s"],
    )
    result: dict[str, object] = {"anchor": anchor, "quick": args.quick, "repeats": args.repeats}
    for name in names:
        module = importlib.import_module(f"bench.bench_{name}")
        result[name] = module.run(ctx)
    result["table"] = [r for name in TABLE_FROM if name in result for r in result[name]["table"]]
    if not args.json:
        print(format_rows(result["table"]))
    emit(result, args.json)
    return 0


def format_rows(rows: list[dict]) -> str:
    """The summary table as Markdown: figure, value, ratio to Reacher-v5, details."""
    lines = ["| figure | value | ratio to Reacher-v5 | details |", "|---|---|---|---|"]
    for r in rows:
        ratio = "" if r["ratio_to_reacher"] is None else f"{r['ratio_to_reacher']:.3g}x"
        details = ", ".join(
            f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
            for k, v in r.items()
            if k not in ("figure", "value", "unit", "ratio_to_reacher")
        )
        lines.append(f"| {r['figure']} | {r['value']:.4g} {r['unit']} | {ratio} | {details} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
