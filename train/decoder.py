"""``jenkins train decoder``: fit the MLP, ridge and Kalman decoders on one NWB session.

All three see the same chronological split (``jenkins_env.data.split_session``): they fit on
the training trials, the validation trials pick the Kalman lag and track the MLP per epoch,
and the held-out test trials give the reported R². ``--out DIR`` receives ``DIR/mlp``,
``DIR/ridge`` and ``DIR/kalman``, each a checkpoint with its model card.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from jenkins_env.cli_output import add_json_flag, emit, fail
from jenkins_env.errors import JenkinsError

DEFAULT_OUT = Path("runs") / "decoder"


def _parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--nwb", help="NWB session (DANDI 000070 layout); default: the embedded synthetic session"
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--epochs", type=int, default=12, help="MLP epochs (default: 12, the paper's)"
    )
    parser.add_argument(
        "--lr", type=float, default=1e-4, help="MLP Adam learning rate (default: 1e-4)"
    )
    parser.add_argument("--batch-size", type=int, default=200, help="MLP batch size (default: 200)")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the MLP's initialisation and shuffling"
    )
    parser.add_argument(
        "--device", default="cpu", help="torch device for the MLP: cpu or cuda (default: cpu)"
    )
    add_json_flag(parser)
    return parser


def train_decoders(session, out: Path, mlp_config, command: str, progress: bool = False) -> dict:
    """Fit, score and save the three decoders (``command`` goes in the cards); the result."""
    from jenkins_env.checkpoint import save_checkpoint
    from jenkins_env.data import default_session_path, split_session
    from jenkins_env.decoders import fit_kalman, fit_mlp, fit_ridge
    from jenkins_env.decoders.evaluate import evaluate_decoder

    parts = split_session(session)
    train, val, test = parts["train"], parts["val"], parts["test"]
    val_arrays = (val.counts, val.velocity, val.trial_starts)
    fits = {
        "mlp": lambda: fit_mlp(
            train.counts, train.velocity, train.trial_starts, mlp_config, val_arrays, progress
        ),
        "ridge": lambda: fit_ridge(train.counts, train.velocity, train.trial_starts),
        "kalman": lambda: fit_kalman(
            train.counts, train.position, train.velocity, train.trial_starts, validation=val_arrays
        ),
    }
    source = Path(session.source)
    training_data = {
        "file": source.name,
        "embedded_default": source.resolve() == default_session_path(progress=False).resolve(),
        "fingerprint": session.fingerprint,
        "n_units": session.n_units,
        "n_trials": session.n_trials,
        "n_bins": session.n_bins,
    }
    split = {
        "rule": "chronological by trial: last 10% test, 10% before it validation, rest training",
        **{
            name: {"n_trials": part.n_trials, "n_bins": part.n_bins} for name, part in parts.items()
        },
    }
    result = {"r2": {}, "r2_xy": {}, "val_r2": {}, "fit_seconds": {}, "checkpoints": {}}
    for name, fit in fits.items():
        started = time.perf_counter()
        decoder = fit()
        seconds = time.perf_counter() - started
        metrics = {"test": evaluate_decoder(decoder, test), "val": evaluate_decoder(decoder, val)}
        decoder.card.update(
            training_data=training_data,
            split=split,
            metrics=metrics,
            command=command,
            seed=mlp_config.seed,
            fit_seconds=round(seconds, 2),
        )
        result["checkpoints"][name] = save_checkpoint(out / name, decoder.to_checkpoint())
        result["r2"][name] = metrics["test"]["r2"]
        result["r2_xy"][name] = metrics["test"]["r2_xy"]
        result["val_r2"][name] = metrics["val"]["r2"]
        result["fit_seconds"][name] = round(seconds, 2)
    result["checkpoint"] = result["checkpoints"]["mlp"]
    result["n_units"] = session.n_units
    result["split"] = split
    return result


def main(argv: list[str], prog: str) -> int:
    args = _parser(prog).parse_args(argv)
    from jenkins_env.data import default_session_path, read_session
    from jenkins_env.decoders import MLPConfig

    try:
        config = MLPConfig(
            epochs=args.epochs,
            lr=args.lr,
            batch_size=args.batch_size,
            seed=args.seed,
            device=args.device,
        )
        session = read_session(args.nwb or default_session_path(progress=not args.json))
        progress = not args.json and sys.stderr.isatty()
        # The command as typed, from prog and argv (not sys.argv, which differs when embedded).
        command = shlex.join([*prog.split(), *argv])
        result = train_decoders(session, args.out, config, command, progress)
    except (JenkinsError, OSError, ValueError) as exc:
        return fail(str(exc), args.json)
    emit(result, args.json)
    return 0
