"""``jenkins train encoder``: fit the transformer (or the analytic) encoder to an NWB session.

The training is :func:`jenkins_env.train.encoder.train_encoder`; its module docstring says how.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import run_command
from jenkins_env.encoders.model import TransformerConfig
from jenkins_env.errors import JenkinsError
from jenkins_env.train.encoder import TrainConfig

TRAINING = (
    ("epochs", int, None),
    ("max_minutes", float, "training budget: CPU minutes on the CPU, wall minutes on a GPU"),
    ("device", str, "cpu, cuda or cuda:N"),
    ("seed", int, None),
    ("batch_size", int, None),
    ("lr", float, None),
    ("sampled_fraction", float, "final share of input bins replaced by the model's own samples"),
    (
        "held_lookahead_fraction",
        float,
        "share of training windows whose look-ahead is the current velocity held for all "
        "40 bins (the console and teleop, where the future is unknown)",
    ),
    (
        "free_run_bound",
        float,
        "keep only epochs whose free-running population rate stays within this fraction of "
        "the data's (5 s windows, planned and held look-ahead); the best of those is saved",
    ),
)
"""The ``TrainConfig`` fields the flags of the same names set: (field, type, help)."""

ARCHITECTURE = (
    ("d_model", "d-model", int, None),
    ("n_layers", "layers", int, None),
    ("n_heads", "heads", int, None),
    ("context", "context", int, "attention window in bins"),
    ("dropout", "dropout", float, None),
)
"""The ``TransformerConfig`` fields the command sets: (field, flag, type, help)."""


ERRORS = (JenkinsError, ValueError, FileNotFoundError)
"""The errors that fail the command with exit status 1."""


def _flags(parser, config, rows) -> None:
    """One flag per ``(field, flag, type, help)`` row, defaulting to ``config``'s field."""
    for field, flag, kind, text in rows:
        parser.add_argument("--" + flag, type=kind, default=getattr(config, field), help=text)


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--nwb", help="NWB session to train on (default: the embedded synthetic one)"
    )
    parser.add_argument("--out", help="checkpoint folder (default: ./encoder_checkpoint)")
    parser.add_argument("--model", choices=("transformer", "analytic"), default="transformer")
    _flags(parser, TrainConfig, [(f, f.replace("_", "-"), t, h) for f, t, h in TRAINING])
    _flags(parser, TransformerConfig, ARCHITECTURE)
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins train encoder") -> int:
    return run_command(build_parser(prog), argv, _train, ERRORS)


def _train(args) -> dict:
    import torch

    from jenkins_env.data import default_session_path
    from jenkins_env.errors import JenkinsError
    from jenkins_env.train.encoder import train_encoder

    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise JenkinsError("--device cuda was given but torch sees no CUDA GPU; use --device cpu")
    transformer = args.model == "transformer"
    training = TrainConfig(**{f: getattr(args, f) for f, _, _ in TRAINING}) if transformer else None
    architecture = {
        field: getattr(args, flag.replace("-", "_")) for field, flag, _, _ in ARCHITECTURE
    }
    log = None if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
    out = Path(args.out or "encoder_checkpoint")
    checkpoint, metrics = train_encoder(
        args.nwb or default_session_path(), out, training, architecture, seed=args.seed, log=log
    )
    return {"checkpoint": str(out), "kind": checkpoint.kind, **metrics}
