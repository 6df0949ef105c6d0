"""``jenkins generate``: synthetic spiking for a trajectory, written as an NWB session.

The session is :func:`jenkins_env.evaluation.generate.generate`'s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_encoder_flag, progress_wanted, run_command
from jenkins_env.errors import JenkinsError

ERRORS = (JenkinsError, KeyError, ValueError)
"""The errors that fail the command with exit status 1."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    add_encoder_flag(parser, "transformer, analytic, generator or a checkpoint folder")
    parser.add_argument(
        "--trajectory",
        default="center-out",
        help="center-out, circle, all, random:N (a smooth random path from seed N), reaches:N "
        "(a calibration block: 700 random centre-out reaches from seed N, a trial each) or a "
        "CSV file of t,x,y rows (s, hand m)",
    )
    parser.add_argument("--out", required=True, metavar="FILE.nwb", help="NWB file to write")
    parser.add_argument("--seconds", type=float, help="cap on each trajectory's duration (s)")
    parser.add_argument(
        "--decoder", default="oracle", help="what drives the follower (see `jenkins eval env`)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the spike sampling")
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins generate") -> int:
    return run_command(build_parser(prog), argv, _generate, ERRORS)


def _generate(args) -> dict:
    from jenkins_env.evaluation.generate import generate

    result = generate(
        Path(args.out),
        encoder=args.encoder,
        trajectory=args.trajectory,
        seconds=args.seconds,
        decoder=args.decoder,
        seed=args.seed,
        progress=progress_wanted(args.json),
    )
    if not args.json:
        print(f"wrote {result['out']}", file=sys.stderr)
    return result
