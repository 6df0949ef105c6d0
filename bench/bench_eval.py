"""Closed-loop evaluation: how long a whole suite takes, serial (1 env) and vectorised.

Runs ``reach-v4`` (64 episodes; 4 with ``--quick``) with the suite's default encoder for the
oracle (no decoder cost) and the shipped MLP, once with ``num_envs=1`` and once with
``num_envs=16``. Env steps per second are also given as a ratio to Reacher-v5 measured in
the same run (a one-episode warm-up runs first, so imports are not
timed). ``identical`` says whether the serial and vectorised reports are equal.
"""

from __future__ import annotations

import time
import warnings

from jenkins_env.evaluation.suite import DEFAULT_SUITE

SUITE = DEFAULT_SUITE
PARALLEL = 16


def _timed(decoder, episodes, num_envs, anchor: float):
    from jenkins_env.evaluation import evaluate

    started = time.perf_counter()
    report = evaluate(decoder, suite=SUITE, episodes=episodes, num_envs=num_envs)
    seconds = time.perf_counter() - started
    steps = sum(e.steps for e in report.episodes)
    return report, {
        "seconds": seconds,
        "env_steps": steps,
        "steps_per_s": steps / seconds,
        "ratio_to_reacher": steps / seconds / anchor,
    }


def run(ctx) -> dict:
    episodes = 4 if ctx.quick else None
    decoders = ("oracle",) if ctx.quick else ("oracle", "mlp")
    result = {"suite": SUITE, "episodes_per_task": episodes or "suite default"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the transformer-missing fallback warning
        _timed("oracle", 1, 1, ctx.anchor_steps_per_s)  # imports and first model loads
        for decoder in decoders:
            serial_report, serial = _timed(decoder, episodes, 1, ctx.anchor_steps_per_s)
            vector_report, vector = _timed(decoder, episodes, PARALLEL, ctx.anchor_steps_per_s)
            result[decoder] = {
                "serial": serial,
                f"vectorised_{PARALLEL}": vector,
                "speedup": serial["seconds"] / vector["seconds"],
                "identical": serial_report == vector_report,
                "success_rate": vector_report.metric("success_rate"),
            }
    return result
