"""``jenkins eval encoder``: closed-loop stability and fidelity of an encoder on held-out movement.

The figures are :func:`jenkins_env.encoders.evaluate.evaluate_encoder`'s; the exit status
is 1 when the run leaves the stability bound.
"""

from __future__ import annotations

import argparse
import sys

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_encoder_flag, progress_wanted, run_command
from jenkins_env.constants import SHIPPED_DECODERS
from jenkins_env.errors import JenkinsError

ERRORS = (JenkinsError, ValueError, KeyError, FileNotFoundError)
"""The errors that fail the command with exit status 1."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    add_encoder_flag(parser)
    parser.add_argument(
        "--decoders",
        default=",".join(SHIPPED_DECODERS),
        help="comma-separated decoders (shipped names or folders) scored per movement kind "
        "(default: %(default)s; 'none' skips)",
    )
    parser.add_argument("--nwb", help="NWB session (default: the embedded synthetic one)")
    parser.add_argument("--seconds", type=float, default=600.0, help="length of the run (s)")
    parser.add_argument("--streams", type=int, default=2, help="independent streams generated")
    parser.add_argument("--seed", type=int, default=0)
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins eval encoder") -> int:
    return run_command(build_parser(prog), argv, _evaluate, ERRORS, message=str)


def _evaluate(args) -> tuple[dict, int]:
    """The figures, and exit status 1 when the run leaves the stability bound."""
    from jenkins_env.data import default_session_path, read_session
    from jenkins_env.encoders import load_encoder
    from jenkins_env.encoders.evaluate import WINDOW_S, evaluate_encoder

    if not args.seconds >= WINDOW_S or args.streams < 1:
        raise ValueError(
            f"--seconds must be at least {WINDOW_S:g} (one window of the stability check) "
            "and --streams at least 1"
        )
    session = read_session(args.nwb or default_session_path())
    encoder = load_encoder(args.encoder, n_units=session.n_units)
    result = evaluate_encoder(
        encoder,
        session,
        seconds=args.seconds,
        n_streams=args.streams,
        decoders=() if args.decoders == "none" else tuple(args.decoders.split(",")),
        seed=args.seed,
        progress=progress_wanted(args.json),
    )
    if not result["same_data_as_training"]:
        print(
            f"warning: the encoder {args.encoder!r} was trained on other data than "
            f"{session.source}; unless that file holds the same units (e.g. spikes this encoder "
            "generated), rates, PSTHs and correlations compare different neurons. Train an "
            f"encoder and decoders on it (jenkins train encoder --nwb {session.source} --out DIR, "
            "jenkins train decoder likewise) and pass them with --encoder and --decoders",
            file=sys.stderr,
        )
    return result, 0 if result["stability"]["within_bound"] else 1
