"""``jenkins eval decoder``: score a decoder checkpoint on a split of an NWB session.

The scores are :func:`jenkins_env.decoders.evaluate.evaluate_decoder`'s.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jenkins_env.commands.output import add_json_flag, emit, fail

SPLITS = ("test", "val", "train", "all")


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--nwb",
        help="NWB session to score on (DANDI 000070 or NLB MC_Maze layout); default: the embedded synthetic one",
    )
    parser.add_argument(
        "--decoder",
        default="mlp",
        help="checkpoint folder (e.g. DIR/mlp from `jenkins train decoder`) or a shipped "
        "decoder: mlp, ridge, kalman, gru (default: mlp)",
    )
    parser.add_argument(
        "--split", choices=SPLITS, default="test", help="trials to score (default: test)"
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins eval decoder") -> int:
    args = build_parser(prog).parse_args(argv)
    from jenkins_env.data import default_session_path, read_session, split_session
    from jenkins_env.decoders.evaluate import evaluate_decoder
    from jenkins_env.decoders.loading import load_decoder
    from jenkins_env.errors import JenkinsError

    try:
        session = read_session(args.nwb or default_session_path(progress=not args.json))
        decoder = load_decoder(args.decoder, n_units=session.n_units)
        part = session if args.split == "all" else split_session(session)[args.split]
    except (JenkinsError, OSError, ValueError) as exc:
        return fail(str(exc), args.json)
    result = {
        "decoder": decoder.kind,
        "checkpoint": str(args.decoder),
        "nwb": args.nwb or Path(session.source).name,
        "split": args.split,
        **evaluate_decoder(decoder, part),
        "same_data_as_training": decoder.card.get("training_data", {}).get("fingerprint")
        == session.fingerprint,
    }
    emit(result, args.json)
    return 0
