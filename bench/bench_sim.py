"""Simulation and IK cost: one 20 ms tick of the two-arm scene, one IK solve."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from jenkins_env.constants import BIN_S, PHYSICS_SUBSTEPS
from jenkins_env.kinematics import IKSolver
from jenkins_env.reach_plane import ReachPlane
from jenkins_env.sim import KochScene

TRACK_SPEED_M_S = 0.3
"""End-effector speed of the tracking benchmark (m/s in the reach plane)."""


def _fastest_block_s(run_block, blocks: int = 5) -> float:
    """Seconds of the fastest of ``blocks`` calls (a busy machine disturbs it less)."""
    fastest = float("inf")
    for _ in range(blocks):
        start = time.perf_counter()
        run_block()
        fastest = min(fastest, time.perf_counter() - start)
    return fastest


def _tick_cost(quick: bool) -> dict[str, float]:
    """Per-tick cost of the physics alone and of a control cycle with targets sent."""
    rng = np.random.default_rng(0)
    ticks = 100 if quick else 1_000
    with KochScene() as scene:
        arms = (scene.leader, scene.follower)
        goals = [rng.uniform(arm.lower_limits, arm.upper_limits, (ticks, 6)) for arm in arms]

        def physics_only():
            scene.reset()
            mujoco.mj_step(scene.model, scene.data, nstep=ticks * PHYSICS_SUBSTEPS)

        def control_cycles():
            scene.reset()
            for tick in range(ticks):
                for arm, goal in zip(arms, goals, strict=True):
                    arm.send_targets(goal[tick])
                scene.tick()

        raw = _fastest_block_s(physics_only) / ticks
        cycle = _fastest_block_s(control_cycles) / ticks
    return {"mj_step_per_tick_us": raw * 1e6, "control_cycle_us": cycle * 1e6}


def _ik_cost(quick: bool) -> dict[str, float]:
    """Cold solves (home to random plane points) and warm tracking solves (one per tick)."""
    plane = ReachPlane.for_arm("follower")
    solver = IKSolver("follower")
    rng = np.random.default_rng(0)
    count = 200 if quick else 2_000
    targets = plane.to_world(rng.uniform(-plane.half_width, plane.half_width, (count, 2)))
    cold_ms, cold_iterations = [], []
    for target in targets:
        start = time.perf_counter()
        result = solver.solve(target)
        cold_ms.append((time.perf_counter() - start) * 1e3)
        cold_iterations.append(result.iterations)
    angles = np.arange(count) * TRACK_SPEED_M_S * BIN_S / 0.06
    circle = plane.to_world(0.06 * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    q = solver.solve(circle[0]).q
    track_ms, track_iterations = [], []
    for target in circle:
        start = time.perf_counter()
        result = solver.solve(target, q)
        track_ms.append((time.perf_counter() - start) * 1e3)
        track_iterations.append(result.iterations)
        q = result.q
    return {
        "ik_cold_ms_median": float(np.median(cold_ms)),
        "ik_cold_ms_p95": float(np.percentile(cold_ms, 95)),
        "ik_cold_iterations_median": float(np.median(cold_iterations)),
        "ik_track_ms_median": float(np.median(track_ms)),
        "ik_track_ms_p95": float(np.percentile(track_ms, 95)),
        "ik_track_iterations_median": float(np.median(track_iterations)),
    }


def run(ctx) -> dict[str, float]:
    """Figures in µs/ms, plus rates as ratios to Reacher-v5 env steps per second."""
    result = {**_tick_cost(ctx.quick), **_ik_cost(ctx.quick)}
    result["ticks_per_s_over_reacher"] = (
        1e6 / result["mj_step_per_tick_us"] / ctx.anchor_steps_per_s
    )
    result["control_cycles_per_s_over_reacher"] = (
        1e6 / result["control_cycle_us"] / ctx.anchor_steps_per_s
    )
    result["ik_track_solves_per_s_over_reacher"] = (
        1e3 / result["ik_track_ms_median"] / ctx.anchor_steps_per_s
    )
    return result
