"""Env throughput: single-env and vectorised steps/s, with the time split by component.

Each figure is also given as a ratio to gymnasium's Reacher-v5 measured in the same run
(``ctx.anchor_steps_per_s``). The split times every call of the encoder, the IK solvers and
the physics tick; "python" is the rest of the step (task, intention, filter, info, plumbing).
The oracle acts (``action = info["intended_velocity"]``), so episodes run their normal course.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from bench.timing import StageTimer

COMPONENTS = ("encoder", "ik", "physics")


def _instrument(encoder, loops) -> StageTimer:
    timer = StageTimer(COMPONENTS)
    timer.wrap(encoder, "step", "encoder")
    for loop in loops:
        for ik in loop.plant.ik.values():
            timer.wrap(ik.solver, "solve", "ik")
        timer.wrap(loop.plant.scene, "tick", "physics")
    return timer


def _report(
    steps: int, elapsed: float, timer: StageTimer, anchor: float, encoder_kind: str
) -> dict:
    rate = steps / elapsed
    split = {name: timer.total(name) / steps for name in COMPONENTS}
    split["python"] = max(elapsed / steps - sum(split.values()), 0.0)
    return {
        "encoder": encoder_kind,
        "steps_per_s": rate,
        "ratio_to_reacher": rate / anchor,
        "ms_per_step": {name: 1e3 * value for name, value in split.items()},
        "share": {name: value * steps / elapsed for name, value in split.items()},
    }


def bench_single(encoder: str, steps: int, anchor: float) -> dict:
    from jenkins_env.envs.reach import JenkinsReachEnv

    env = JenkinsReachEnv(encoder=encoder)
    timer = _instrument(env.encoder, [env.loop])
    _, info = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(info["intended_velocity"])
        if terminated or truncated:
            _, info = env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return _report(steps, elapsed, timer, anchor, env.encoder.card.get("kind", encoder))


def bench_vector(encoder: str, num_envs: int, steps: int, anchor: float) -> dict:
    from jenkins_env.envs.vector import JenkinsVectorEnv

    env = JenkinsVectorEnv(num_envs, encoder=encoder)
    timer = _instrument(env.encoder, env.loops)
    _, info = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, _, _, info = env.step(np.asarray(info["intended_velocity"]))
    elapsed = time.perf_counter() - start
    env.close()
    report = _report(
        steps * num_envs, elapsed, timer, anchor, env.encoder.card.get("kind", encoder)
    )
    report["num_envs"] = num_envs
    return report


def run(ctx) -> dict:
    anchor = float(ctx.anchor_steps_per_s)
    single_steps = 200 if ctx.quick else 1000
    vector_steps = 10 if ctx.quick else 50
    results = {"anchor_reacher_steps_per_s": anchor}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a missing transformer falls back to analytic
        for encoder in ("analytic", "transformer"):
            results[f"single_{encoder}"] = bench_single(encoder, single_steps, anchor)
        for num_envs in (16, 64):
            results[f"vector{num_envs}_transformer"] = bench_vector(
                "transformer", num_envs, vector_steps, anchor
            )
    return results
