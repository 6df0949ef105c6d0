"""``jenkins train decoder``: fit the MLP, ridge, Kalman and GRU decoders on one NWB session.

The fitting is :func:`jenkins_env.train.decoder.train_decoders`.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import progress_wanted, run_command
from jenkins_env.decoders.gru import GRUConfig
from jenkins_env.decoders.mlp import MLPConfig

DEFAULT_OUT = Path("runs") / "decoder"
DEFAULT_MLP = MLPConfig()
DEFAULT_GRU = GRUConfig()

MLP_OPTIONS = (
    ("epochs", int, "epochs"),
    ("lr", float, "Adam learning rate"),
    ("batch_size", int, "batch size"),
    ("window_bins", int, "window in 20 ms bins"),
    ("dropout", float, "dropout after each hidden layer"),
    ("weight_decay", float, "Adam weight decay"),
    ("members", int, "networks averaged (an ensemble from seeds seed, seed+1, ...)"),
    ("temporal_filters", int, "learned temporal filters per unit (0: every bin its own weights)"),
)
"""The MLP settings the command exposes: (``MLPConfig`` field, type, what it is)."""

GRU_OPTIONS = (
    ("epochs", int, "epochs"),
    ("hidden", int, "state size"),
    ("members", int, "networks averaged (seeds seed, seed+1, ...)"),
)
"""The GRU settings the command exposes as ``--gru-<field>``: (``GRUConfig`` field, type, what)."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--nwb",
        help="NWB session (DANDI 000070 or NLB MC_Maze layout); default: the embedded synthetic "
        "session",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    for name, kind, what in MLP_OPTIONS:
        default = getattr(DEFAULT_MLP, name)
        parser.add_argument(
            "--" + name.replace("_", "-"),
            type=kind,
            default=default,
            help=f"MLP {what} (default: {default:g})",
        )
    parser.add_argument(
        "--hidden",
        type=int,
        nargs=2,
        default=list(DEFAULT_MLP.hidden),
        metavar=("FIRST", "SECOND"),
        help="MLP hidden layer sizes of one member (default: %(default)s; the paper's: 256 128)",
    )
    for name, kind, what in GRU_OPTIONS:
        default = getattr(DEFAULT_GRU, name)
        parser.add_argument(
            "--gru-" + name, type=kind, default=default, help=f"GRU {what} (default: {default:g})"
        )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the MLP's and the GRU's initialisation and shuffling",
    )
    parser.add_argument(
        "--lr-schedule",
        choices=("cosine", "constant"),
        default="cosine" if DEFAULT_MLP.cosine_lr else "constant",
        help="MLP learning rate: cosine-annealed to zero, or constant (default: %(default)s; "
        "the paper's recipe: --window-bins 50 --dropout 0 --weight-decay 0 --lr 1e-4 "
        "--epochs 12 --lr-schedule constant --temporal-filters 0 --members 1 --hidden 256 128 "
        "--teacher none)",
    )
    parser.add_argument(
        "--teacher",
        default="gru",
        help="the MLP's targets: gru = the velocity the GRU fitted in this run decodes "
        "(distillation, the default), none = the recorded velocity, or a decoder folder",
    )
    parser.add_argument(
        "--unlabeled",
        action="append",
        default=[],
        metavar="NWB",
        help="an NWB session of the same units whose spikes the teacher decodes for the MLP to "
        "learn from too (its velocity is not used; repeatable; the shipped MLP's: "
        "`jenkins data synth --trials 4000 --out runs/unlabeled_4000.nwb`)",
    )
    parser.add_argument(
        "--labelled",
        action="append",
        default=[],
        metavar="NWB",
        help="an NWB session of the same units whose trials the MLP fits with their recorded "
        "velocity too, never distilled (repeatable; e.g. a calibration block of the env's reaches: "
        "`jenkins generate --encoder generator --trajectory reaches:0 --out runs/reaches_0.nwb`)",
    )
    parser.add_argument(
        "--device",
        default="cpu",
        help="torch device for the MLP and the GRU: cpu or cuda (default: cpu)",
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins train decoder") -> int:
    from jenkins_env.errors import JenkinsError

    def train(args) -> dict:
        from jenkins_env.data import default_session_path, read_session
        from jenkins_env.train.decoder import train_decoders

        config = MLPConfig(
            **{name: getattr(args, name) for name, _, _ in MLP_OPTIONS},
            seed=args.seed,
            device=args.device,
            cosine_lr=args.lr_schedule == "cosine",
            teacher=None if args.teacher == "none" else args.teacher,
            unlabeled=tuple(args.unlabeled),
            labelled=tuple(args.labelled),
            hidden=tuple(args.hidden),
        )
        gru_config = GRUConfig(
            **{name: getattr(args, "gru_" + name) for name, _, _ in GRU_OPTIONS},
            seed=args.seed,
            device=args.device,
        )
        session = read_session(args.nwb or default_session_path(progress=not args.json))
        # The command as typed, from prog and argv (not sys.argv, which differs when embedded).
        command = shlex.join([*prog.split(), *argv])
        return train_decoders(
            session, args.out, config, command, progress_wanted(args.json), gru_config
        )

    return run_command(build_parser(prog), argv, train, (JenkinsError, OSError, ValueError))
