"""Encoders: planned hand movement -> synthetic motor-cortex spike counts, one 20 ms bin a step.

``load_encoder("transformer")`` gives the paper's autoregressive transformer (shipped in
``models/encoder/``); ``load_encoder("analytic")`` the velocity-tuned regression baseline
(``models/encoder_analytic/``); ``load_encoder("generator")`` the embedded default session's
own spiking model (the ground truth the others learn); any other string is a checkpoint folder.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from jenkins_env.checkpoint import load_checkpoint
from jenkins_env.encoders.analytic import AnalyticEncoder
from jenkins_env.encoders.base import Encoder
from jenkins_env.encoders.generator import GeneratorEncoder
from jenkins_env.encoders.lookahead import lookahead_windows
from jenkins_env.encoders.streaming import TransformerEncoder
from jenkins_env.errors import CheckpointError
from jenkins_env.resources import model_path

__all__ = [
    "AnalyticEncoder",
    "Encoder",
    "GeneratorEncoder",
    "TransformerEncoder",
    "load_encoder",
    "lookahead_windows",
    "SHIPPED",
]

SHIPPED = {"transformer": "encoder", "analytic": "encoder_analytic"}
"""Names of the shipped encoders and their folders under ``models/``."""

GENERATOR = "generator"
"""The name of the default session's own spiking model (:class:`GeneratorEncoder`)."""

TRAIN_HINT = "jenkins train encoder --nwb FILE --out DIR"


def _from_folder(folder: Path, n_units: int | None) -> Encoder:
    checkpoint = load_checkpoint(folder, kind="encoder", n_units=n_units)
    if checkpoint.kind == "encoder/transformer":
        return TransformerEncoder.from_checkpoint(checkpoint)
    if checkpoint.kind == "encoder/analytic":
        return AnalyticEncoder.from_checkpoint(checkpoint)
    raise CheckpointError(
        f"{folder} holds an unknown encoder kind {checkpoint.kind!r}; "
        "valid kinds: encoder/analytic, encoder/transformer"
    )


def load_encoder(path_or_name: str | Path = "transformer", n_units: int | None = None) -> Encoder:
    """A shipped encoder by name (``transformer``, ``analytic``, ``generator``) or one from a
    checkpoint folder.

    When the shipped transformer is missing, the shipped analytic encoder is returned with a
    warning saying how to train a transformer; an explicit folder that is not a checkpoint
    raises ``CheckpointError``. ``n_units`` (if given) must match the checkpoint.
    """
    name = str(path_or_name)
    if name == GENERATOR:
        encoder = GeneratorEncoder.default_session()
        if n_units is not None and n_units != encoder.n_units:
            raise CheckpointError(
                f"the generator encoder has the default session's {encoder.n_units} units, not "
                f"{n_units}; it models the embedded session only"
            )
        return encoder
    if name in SHIPPED:
        folder = model_path(SHIPPED[name])
        if name == "transformer" and not (folder / "weights.pt").is_file():
            warnings.warn(
                f"no trained transformer encoder in {folder}; using the analytic encoder. "
                f"Train one with `{TRAIN_HINT}` and pass its folder.",
                stacklevel=2,
            )
            return load_encoder("analytic", n_units)
        return _from_folder(folder, n_units)
    folder = Path(name)
    if not folder.exists():
        raise CheckpointError(
            f"no encoder {name!r}: not a valid name ({', '.join(sorted([*SHIPPED, GENERATOR]))}) "
            f"and no such folder. Train one with `{TRAIN_HINT}`."
        )
    return _from_folder(folder, n_units)
