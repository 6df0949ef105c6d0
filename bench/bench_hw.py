"""One ``jenkins teleop`` tick over the emulated Dynamixel buses against the 20 ms budget.

The buses are ``jenkins hw emulate`` in its own process (as a USB adapter would be), spoken
to by the real dynamixel-sdk; the loop is ``jenkins_env.hw.teleop.run`` on the shipped
transformer encoder and MLP decoder. A tick is the env's hardware step: the Sync Reads of
both arms' six positions (sent together: the follower's is its bus check), FK, encoder,
decoder, cursor filter, IK and the Sync Write of the follower's six goals. Reported: the tick's work
time (median, 99th percentile as a share of the budget, missed ticks) and the median time
of each stage, the median of ``ctx.repeats`` runs. A real bus adds the USB adapter's
latency to each Sync Read (set its latency timer to 1 ms).

Teleop ticks 20 ms apart leave the CPU idle in between: the caches go cold, so a stage
costs more here than back to back (the encoder step, for one: see the issue 16 notes).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from bench.timing import StageTimer, repeated, row

REPLY_LATENCY_MS = 100.0
"""Generous reply timeouts (~0.2 s): the emulator process may wait for a busy CPU. A reply
that comes sooner is read at once, so this does not slow the ticks measured."""
STAGES = ("arms_sync_read", "encoder", "decoder", "ik", "follower_sync_write")


def _calibration(arm: str):
    """What calibrating a fresh emulated arm gives: homing 0, +-1000 ticks about mid-range."""
    from jenkins_env.constants import JOINT_NAMES
    from jenkins_env.hw.calibration import Calibration, JointCalibration, model_mid_range
    from jenkins_env.hw.control_table import ARM_MODELS, SERVO_IDS

    mids = model_mid_range(arm)
    return Calibration(
        arm,
        tuple(
            JointCalibration(j, SERVO_IDS[j], m, 0, 1047, 3047, float(mid), 1)
            for j, m, mid in zip(JOINT_NAMES, ARM_MODELS[arm], mids, strict=True)
        ),
    )


def _instrument(envs, controller) -> StageTimer:
    from jenkins_env.hw.teleop import plant_of

    plant = plant_of(envs)
    timer = StageTimer(STAGES)
    timer.wrap(plant.follower, "read_joints_with", "arms_sync_read")
    timer.wrap(envs.unwrapped.encoder, "step", "encoder")
    timer.wrap(controller, "act", "decoder")
    timer.wrap(plant.ik["follower"].solver, "solve", "ik")
    timer.wrap(plant.follower, "send_targets", "follower_sync_write")
    return timer


def run(ctx) -> dict:
    from jenkins_env.evaluation.controllers import resolve_decoder
    from jenkins_env.hw.teleop import make_envs
    from jenkins_env.hw.teleop import run as run_teleop

    seconds = 2.0 if ctx.quick else 10.0
    emulate = [sys.executable, "-m", "jenkins_env.cli", "hw", "emulate", "--move-leader"]
    lifetime = ctx.repeats * (seconds + 30) + 60
    emulator = subprocess.Popen(
        [*emulate, "--seconds", str(lifetime), "--json"], stdout=subprocess.PIPE, text=True
    )
    try:
        ports = json.loads(emulator.stdout.readline())["ports"]
        with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the analytic fallback when no transformer ships
            calibrations = {
                f"{arm}_calibration": str(_calibration(arm).save(Path(folder) / f"{arm}.json"))
                for arm in ("leader", "follower")
            }
            envs = make_envs(
                ports["leader"],
                ports["follower"],
                encoder="transformer",
                latency_ms=REPLY_LATENCY_MS,
                **calibrations,
            )
            try:
                decoder = resolve_decoder("mlp", n_units=envs.unwrapped.n_units)
                timer = _instrument(envs, decoder)

                def measure(anchor: float) -> dict:
                    for samples in timer.samples.values():
                        samples.clear()
                    timing = run_teleop(envs, decoder, seconds)[0]["timing"]
                    return _figures(timing, timer, anchor)

                result = repeated(measure, ctx)
                kinds = {"encoder": envs.unwrapped.encoder.card.get("kind"), "decoder": "mlp"}
            finally:
                envs.close()
    finally:
        _stop(emulator)
    table = [
        row(
            "`jenkins teleop` tick over the emulated bus, p99",
            result["tick_p99_ms"],
            "ms",
            None,
            share_of_budget=result["p99_share_of_budget"],
            median_ms=result["tick_median_ms"],
            missed_ticks=result["missed_ticks"],
            encoder_stage_ms=result["stage_median_ms"]["encoder"],
        )
    ]
    return {**kinds, **result, "table": table}


def _stop(emulator: subprocess.Popen, ceiling_s: float = 120.0) -> None:
    """Ctrl-C the emulator and wait for it (killed if it has not gone within ``ceiling_s``)."""
    emulator.send_signal(signal.SIGINT)
    try:
        emulator.communicate(timeout=ceiling_s)
    except subprocess.TimeoutExpired:
        emulator.kill()
        emulator.communicate()


def _figures(timing: dict, timer: StageTimer, anchor: float) -> dict:
    stages = {name: 1e3 * float(np.median(v)) for name, v in timer.samples.items() if v}
    stages["other"] = max(timing["work_median_ms"] - sum(stages.values()), 0.0)
    loop_hz = 1e3 / timing["work_median_ms"]
    return {
        "ticks": timing["ticks"],
        "budget_ms": timing["budget_ms"],
        "tick_median_ms": timing["work_median_ms"],
        "tick_p99_ms": timing["work_p99_ms"],
        "p99_share_of_budget": timing["work_p99_ms"] / timing["budget_ms"],
        "missed_ticks": timing["missed_ticks"],
        "period_median_ms": timing["period_median_ms"],
        "period_p99_ms": timing["period_p99_ms"],
        "stage_median_ms": stages,
        "max_loop_hz": loop_hz,
        "max_loop_hz_ratio_to_reacher": loop_hz / anchor,
    }
