"""``jenkins train encoder``: fit the transformer (or the analytic) encoder to an NWB session.

The training is :func:`jenkins_env.train.encoder.train_encoder`; its module docstring says how.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jenkins_env.commands.output import add_json_flag, emit, fail
from jenkins_env.encoders.model import TransformerConfig
from jenkins_env.train.encoder import TrainConfig

TRAINING = (
    "epochs",
    "max_minutes",
    "batch_size",
    "lr",
    "sampled_fraction",
    "held_lookahead_fraction",
    "free_run_bound",
    "seed",
    "device",
)
"""The ``TrainConfig`` fields the flags of the same names set."""

ARCHITECTURE = {
    "d_model": "d_model",
    "n_layers": "layers",
    "n_heads": "heads",
    "context": "context",
    "dropout": "dropout",
}
"""``TransformerConfig`` field -> the flag (its attribute) that sets it."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--nwb", help="NWB session to train on (default: the embedded synthetic one)"
    )
    parser.add_argument("--out", help="checkpoint folder (default: ./encoder_checkpoint)")
    parser.add_argument("--model", choices=("transformer", "analytic"), default="transformer")
    parser.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=TrainConfig.max_minutes,
        help="training budget: CPU minutes on the CPU, wall minutes on a GPU",
    )
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-size", type=int, default=TrainConfig.batch_size)
    parser.add_argument("--lr", type=float, default=TrainConfig.lr)
    parser.add_argument(
        "--sampled-fraction",
        type=float,
        default=TrainConfig.sampled_fraction,
        help="final share of input bins replaced by the model's own samples",
    )
    parser.add_argument(
        "--held-lookahead-fraction",
        type=float,
        default=TrainConfig.held_lookahead_fraction,
        help="share of training windows whose look-ahead is the current velocity held for all "
        "40 bins (the console and teleop, where the future is unknown)",
    )
    parser.add_argument(
        "--free-run-bound",
        type=float,
        default=TrainConfig.free_run_bound,
        help="keep only epochs whose free-running population rate stays within this fraction of "
        "the data's (5 s windows, planned and held look-ahead); the best of those is saved",
    )
    parser.add_argument("--d-model", type=int, default=TransformerConfig.d_model)
    parser.add_argument("--layers", type=int, default=TransformerConfig.n_layers)
    parser.add_argument("--heads", type=int, default=TransformerConfig.n_heads)
    parser.add_argument(
        "--context", type=int, default=TransformerConfig.context, help="attention window in bins"
    )
    parser.add_argument("--dropout", type=float, default=TransformerConfig.dropout)
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins train encoder") -> int:
    args = build_parser(prog).parse_args(argv)
    import torch

    from jenkins_env.data import default_session_path
    from jenkins_env.errors import JenkinsError
    from jenkins_env.train.encoder import train_encoder

    try:
        if args.device.startswith("cuda") and not torch.cuda.is_available():
            raise JenkinsError(
                "--device cuda was given but torch sees no CUDA GPU; use --device cpu"
            )
        transformer = args.model == "transformer"
        training = TrainConfig(**{f: getattr(args, f) for f in TRAINING}) if transformer else None
        architecture = {field: getattr(args, flag) for field, flag in ARCHITECTURE.items()}
        log = None if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
        out = Path(args.out or "encoder_checkpoint")
        checkpoint, metrics = train_encoder(
            args.nwb or default_session_path(), out, training, architecture, seed=args.seed, log=log
        )
    except (JenkinsError, ValueError, FileNotFoundError) as exc:
        return fail(str(exc), args.json)
    emit({"checkpoint": str(out), "kind": checkpoint.kind, **metrics}, args.json)
    return 0
