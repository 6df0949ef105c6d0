"""Run every ``bench/bench_*.py`` module after measuring the Reacher-v5 anchor once."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import time
from dataclasses import dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from jenkins_env.cli_output import add_json_flag, emit, fail  # noqa: E402
from jenkins_env.errors import unknown_name  # noqa: E402


@dataclass(frozen=True)
class BenchContext:
    """What every benchmark's ``run(ctx)`` gets."""

    quick: bool
    anchor_steps_per_s: float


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
    add_json_flag(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    names = benchmark_names()
    if args.only is not None:
        if args.only not in names:
            return fail(str(unknown_name("benchmark", args.only, names).args[0]), args.json)
        names = [args.only]
    anchor = measure_anchor(args.quick)
    ctx = BenchContext(quick=args.quick, anchor_steps_per_s=anchor["reacher_v5_steps_per_s"])
    result: dict[str, object] = {"anchor": anchor, "quick": args.quick}
    for name in names:
        module = importlib.import_module(f"bench.bench_{name}")
        result[name] = module.run(ctx)
    emit(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
