"""One teleoperation tick over the emulated Dynamixel buses against the 20 ms budget.

The buses are ``jenkins hw emulate`` in its own process (as a USB adapter would be), spoken
to by the real dynamixel-sdk. A tick is what ``jenkins teleop`` does every 20 ms: Sync Read
of the leader's six positions, FK, encoder, decoder, decay filter, IK, Sync Write of the
follower's six goals, and the follower's Sync Read health check. Reported: the tick's work
time (median, 99th percentile, missed ticks) and the median time of each stage. A real
bus adds the USB adapter's latency to each Sync Read (set its latency timer to 1 ms).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import warnings

import numpy as np

from bench.timing import StageTimer

STAGES = ("leader_sync_read", "encoder", "decoder", "ik", "follower_sync_write", "follower_check")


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


def _models():
    from jenkins_env.decoders import load_decoder
    from jenkins_env.encoders import load_encoder

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the analytic fallback when no transformer ships
        encoder = load_encoder("transformer")
    decoder = load_decoder("mlp", n_units=encoder.n_units)
    return encoder, decoder


def run(ctx) -> dict:
    import torch

    from jenkins_env.hw.arm import DynamixelArm
    from jenkins_env.hw.leader import LeaderArm
    from jenkins_env.hw.teleop import Teleop
    from jenkins_env.hw.teleop import run as run_teleop

    torch.set_num_threads(1)
    seconds = 2.0 if ctx.quick else 10.0
    encoder, decoder = _models()
    command = [sys.executable, "-m", "jenkins_env.cli", "hw", "emulate", "--move-leader"]
    emulator = subprocess.Popen(
        [*command, "--seconds", str(seconds + 60), "--json"], stdout=subprocess.PIPE, text=True
    )
    try:
        ports = json.loads(emulator.stdout.readline())["ports"]
        with (
            LeaderArm.connect(ports["leader"], _calibration("leader")) as leader,
            DynamixelArm.connect(ports["follower"], _calibration("follower")) as follower,
        ):
            teleop = Teleop(leader, follower, encoder, decoder)
            timer = StageTimer(STAGES)
            timer.wrap(leader, "read_joints", "leader_sync_read")
            timer.wrap(encoder, "step", "encoder")
            timer.wrap(decoder, "step", "decoder")
            timer.wrap(teleop.ik, "solve", "ik")
            timer.wrap(follower, "send_targets", "follower_sync_write")
            teleop.start()
            timer.wrap(follower, "read_joints", "follower_check")
            for samples in timer.samples.values():
                samples.clear()
            result = run_teleop(teleop, seconds)
    finally:
        emulator.send_signal(signal.SIGINT)
        emulator.communicate(timeout=10)
    timing = result["timing"]
    stages = {name: 1e3 * float(np.median(v)) for name, v in timer.samples.items() if v}
    stages["other"] = max(timing["work_median_ms"] - sum(stages.values()), 0.0)
    loop_hz = 1e3 / timing["work_median_ms"]
    return {
        "encoder": encoder.card.get("kind"),
        "decoder": decoder.card.get("kind"),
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
        "max_loop_hz_ratio_to_reacher": loop_hz / ctx.anchor_steps_per_s,
    }
