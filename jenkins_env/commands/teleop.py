"""``jenkins teleop``: leader arm -> encoder -> decoder -> follower arm at 50 Hz.

The loop itself is :func:`jenkins_env.hw.teleop.run` on :func:`jenkins_env.hw.teleop.make_envs`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jenkins_env.commands.output import add_json_flag, emit, fail
from jenkins_env.commands.shared import add_bus_flags, add_encoder_flag, progress_wanted


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Drive the follower from the leader through the encoder and decoder at "
        "50 Hz: the env's closed loop on the real arms, the user's hand the leader.",
    )
    parser.add_argument("--leader", required=True, help="serial port of the leader arm")
    parser.add_argument("--follower", required=True, help="serial port of the follower arm")
    parser.add_argument("--leader-calibration", type=Path, default=None)
    parser.add_argument("--follower-calibration", type=Path, default=None)
    add_encoder_flag(parser, "shipped name or checkpoint dir")
    parser.add_argument("--decoder", default="mlp", help="shipped name or checkpoint dir")
    parser.add_argument("--seconds", type=float, default=None, help="default: until Ctrl-C")
    parser.add_argument(
        "--decay",
        type=float,
        help="cursor filter position decay (default: the env's 1; paper: 0.95)",
    )
    parser.add_argument(
        "--smoothing", type=float, help="cursor filter velocity smoothing (s; default: the env's)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the spike sampling")
    add_bus_flags(parser)
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins teleop") -> int:
    args = build_parser(prog).parse_args(argv)
    if args.seconds is not None and args.seconds <= 0:
        return fail(f"--seconds must be positive, got {args.seconds}", args.json)
    from jenkins_env.decoders import load_decoder
    from jenkins_env.errors import JenkinsError
    from jenkins_env.hw.teleop import make_envs, plant_of, run

    chosen = {
        "leader_calibration": args.leader_calibration,
        "follower_calibration": args.follower_calibration,
        "decay": args.decay,
        "smoothing_s": args.smoothing,
    }
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in chosen.items() if v is not None}
    settings |= {"encoder": args.encoder, "latency_ms": args.latency_ms, "baudrate": args.baud}
    envs = None
    try:
        envs = make_envs(args.leader, args.follower, **settings)
        decoder = load_decoder(args.decoder, n_units=envs.unwrapped.n_units)
        result, _ = run(
            envs, decoder, args.seconds, seed=args.seed, progress=progress_wanted(args.json)
        )
    except (JenkinsError, ValueError) as exc:
        if envs is not None:
            _print_timing(plant_of(envs))
        return fail(str(exc), args.json)
    finally:
        if envs is not None:
            envs.close()
    result |= {"leader": args.leader, "follower": args.follower}
    result |= {
        "encoder": envs.unwrapped.encoder.card.get("kind"),
        "decoder": decoder.card.get("kind"),
    }
    emit(result, args.json)
    return 0


def _print_timing(plant) -> None:
    stats = plant.timing()
    if stats.get("ticks"):
        print(
            f"loop timing: {stats['ticks']} ticks, median {stats['work_median_ms']:.2f} ms, "
            f"p99 {stats['work_p99_ms']:.2f} ms, missed {stats['missed_ticks']}",
            file=sys.stderr,
        )
