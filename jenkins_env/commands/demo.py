"""``jenkins demo``: the loop end to end, headless, on the shipped weights.

The run is :func:`jenkins_env.demo.run_demo`; its module docstring says what the metrics mean.
"""

from __future__ import annotations

import argparse

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_encoder_flag, progress_wanted, run_command
from jenkins_env.errors import JenkinsError

ERRORS = (JenkinsError, ValueError, FileNotFoundError)
"""The errors that fail the command with exit status 1."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    parser.add_argument(
        "--trajectory",
        default="all",
        help="center-out, circle, all (both, the default), random:N (a smooth random path at "
        "reaching speeds from seed N), reaches:N (a block of 700 random centre-out reaches from "
        "seed N) or a CSV file of t,x,y rows (s, hand m)",
    )
    parser.add_argument(
        "--seconds", type=float, help="cap on each trajectory's duration (s; default: all of it)"
    )
    add_encoder_flag(parser)
    parser.add_argument(
        "--decoder", default="mlp", help="mlp, ridge, kalman, gru, oracle, ppo or a folder"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first segment's episode")
    parser.add_argument(
        "--decay",
        type=float,
        help="cursor filter position decay (default: the env's 1 = exact integration; "
        "the paper's filter: 0.95)",
    )
    parser.add_argument(
        "--smoothing", type=float, help="cursor filter velocity smoothing time constant (s)"
    )
    parser.add_argument(
        "--intention",
        default="feedback",
        choices=("feedback", "open_loop"),
        help="feedback: the user steers the follower along the path (default); "
        "open_loop: the hand replays the path as it is",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="run the paths this many times on fresh seeds and report each metric's mean and "
        "sd over the runs (one run's R² swings by a few hundredths; default: 1)",
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins demo") -> int:
    return run_command(build_parser(prog), argv, _demo, ERRORS)


def _demo(args) -> dict:
    if args.seconds is not None and not args.seconds > 0:
        raise ValueError(f"--seconds must be positive, got {args.seconds}")
    if args.repeats < 1:
        raise ValueError(f"--repeats must be at least 1, got {args.repeats}")
    from jenkins_env.demo import run_demo

    return run_demo(
        args.out,
        trajectory=args.trajectory,
        seconds=args.seconds,
        encoder=args.encoder,
        decoder=args.decoder,
        seed=args.seed,
        decay=args.decay,
        smoothing_s=args.smoothing,
        intention=args.intention,
        repeats=args.repeats,
        progress=progress_wanted(args.json),
    )
