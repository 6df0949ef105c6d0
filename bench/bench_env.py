"""Env throughput: single-env and vectorised steps/s, with the time split by component.

Each figure is a ratio to gymnasium's Reacher-v5 measured right before it, the median of
``ctx.repeats`` repetitions on the same env. The split times every call of the encoder, the
IK solvers and the physics tick; "python" is the rest of the step (task, intention, filter,
info, plumbing). The vector env runs twice: in one process (``workers=1``, with the split)
and in one process per available core (``workers="auto"``, the headline figure); its CPU
time (this process's threads and its worker processes) gives its env steps per second per
busy core, so how it scales with cores shows. The oracle acts
(``action = info["intended_velocity"]``), so episodes run their normal course.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from bench.timing import StageTimer, cores_available, cpu_seconds, repeated, row

COMPONENTS = ("encoder", "ik", "physics")
VECTOR_SIZES = (16, 64)
SINGLE_ENCODERS = ("transformer", "analytic", "generator")
"""The encoders a single env is timed with (``generator``: the session's own model)."""


def _instrument(encoder, loops) -> StageTimer:
    timer = StageTimer(COMPONENTS)
    timer.wrap(encoder, "step", "encoder")
    for loop in loops:
        for ik in loop.plant.ik.values():
            timer.wrap(ik.solver, "solve", "ik")
        timer.wrap(loop.plant.scene, "tick", "physics")
    return timer


def _timed_steps(step, steps: int, timer: StageTimer, env_steps_per_step: int) -> dict:
    """Run ``step()`` ``steps`` times: rate, CPU use and the per-env-step split (ms)."""
    for samples in timer.samples.values():
        samples.clear()
    cpu_start, start = cpu_seconds(), time.perf_counter()
    for _ in range(steps):
        step()
    elapsed, cpu = time.perf_counter() - start, cpu_seconds() - cpu_start
    env_steps = steps * env_steps_per_step
    split = {name: timer.total(name) / env_steps for name in COMPONENTS}
    split["python"] = max(elapsed / env_steps - sum(split.values()), 0.0)
    return {
        "steps_per_s": env_steps / elapsed,
        "busy_cores": cpu / elapsed,
        "steps_per_cpu_s": env_steps / cpu,
        "ms_per_step": {name: 1e3 * value for name, value in split.items()},
        "share": {name: value * env_steps / elapsed for name, value in split.items()},
    }


def bench_single(encoder: str, steps: int, ctx) -> dict:
    from jenkins_env.envs.reach import JenkinsReachEnv

    env = JenkinsReachEnv(encoder=encoder)
    timer = _instrument(env.encoder, [env.loop])
    state = {"info": env.reset(seed=0)[1]}

    def step():
        _, _, terminated, truncated, state["info"] = env.step(state["info"]["intended_velocity"])
        if terminated or truncated:
            state["info"] = env.reset()[1]

    def measure(anchor: float) -> dict:
        result = _timed_steps(step, steps, timer, 1)
        return {**result, "ratio_to_reacher": result["steps_per_s"] / anchor}

    result = repeated(measure, ctx)
    env.close()
    return {"encoder": env.encoder.card.get("kind", encoder), **result}


def bench_vector(encoder: str, num_envs: int, steps: int, ctx, workers: int | str = 1) -> dict:
    from jenkins_env.envs.vector import JenkinsVectorEnv

    env = JenkinsVectorEnv(num_envs, encoder=encoder, workers=workers)
    timer = _instrument(env.encoder, env.loops if env.workers == 1 else [])
    state = {"info": env.reset(seed=0)[1]}

    def step():
        state["info"] = env.step(np.asarray(state["info"]["intended_velocity"]))[4]

    def measure(anchor: float) -> dict:
        result = _timed_steps(step, steps, timer, num_envs)
        return {**result, "ratio_to_reacher": result["steps_per_s"] / anchor}

    result = repeated(measure, ctx)
    env.close()
    kind = env.encoder.card.get("kind", encoder)
    if env.workers > 1:  # the split is timed in this process only
        result.pop("ms_per_step")
        result.pop("share")
    return {"encoder": kind, "num_envs": num_envs, "workers": env.workers, **result}


def _split(result: dict) -> dict:
    return {f"{name}_ms": value for name, value in result["ms_per_step"].items()}


def run(ctx) -> dict:
    single_steps = 200 if ctx.quick else 1000
    vector_steps = 10 if ctx.quick else 50
    results = {"cores_available": cores_available()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a missing transformer falls back to analytic
        for encoder in SINGLE_ENCODERS:
            results[f"single_{encoder}"] = bench_single(encoder, single_steps, ctx)
        for num_envs in VECTOR_SIZES[-1:] if ctx.quick else VECTOR_SIZES:
            results[f"vector{num_envs}_transformer"] = bench_vector(
                "transformer", num_envs, vector_steps, ctx
            )
        results[f"vector{VECTOR_SIZES[-1]}_transformer_workers"] = bench_vector(
            "transformer", VECTOR_SIZES[-1], vector_steps, ctx, workers="auto"
        )
    table = [
        row(
            f"single env, {encoder} encoder",
            results[f"single_{encoder}"]["steps_per_s"],
            "steps/s",
            results[f"single_{encoder}"]["ratio_to_reacher"],
            **_split(results[f"single_{encoder}"]),
        )
        for encoder in SINGLE_ENCODERS
    ]
    one = results[f"vector{VECTOR_SIZES[-1]}_transformer"]
    spread = results[f"vector{VECTOR_SIZES[-1]}_transformer_workers"]
    table.append(
        row(
            f"{VECTOR_SIZES[-1]} vector envs, transformer encoder, {spread['workers']} processes",
            spread["steps_per_s"],
            "env steps/s",
            spread["ratio_to_reacher"],
            steps_per_s_per_busy_core=spread["steps_per_cpu_s"],
            busy_cores=spread["busy_cores"],
            cores_available=results["cores_available"],
            one_process_steps_per_s=one["steps_per_s"],
            one_process_ratio=one["ratio_to_reacher"],
            one_process_steps_per_s_per_busy_core=one["steps_per_cpu_s"],
            **_split(one),
        )
    )
    return {**results, "table": table}
