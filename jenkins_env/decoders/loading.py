"""Loading decoders: the shipped ones by name (``models/decoder/<kind>``) or any checkpoint folder."""

from __future__ import annotations

from pathlib import Path

from jenkins_env.checkpoint import CARD_FILE, load_checkpoint
from jenkins_env.constants import BIN_S
from jenkins_env.decoders.base import CardDecoder
from jenkins_env.decoders.gru import GRUDecoder
from jenkins_env.decoders.kalman import KalmanDecoder
from jenkins_env.decoders.mlp import MLPDecoder
from jenkins_env.decoders.ridge import RidgeDecoder
from jenkins_env.errors import CheckpointError
from jenkins_env.resources import model_path

DECODERS: dict[str, type[CardDecoder]] = {
    "mlp": MLPDecoder,
    "ridge": RidgeDecoder,
    "kalman": KalmanDecoder,
    "gru": GRUDecoder,
}
"""Decoder kinds by name; a checkpoint's card kind is ``decoder/<name>``."""

TRAIN_HINT = "jenkins train decoder --nwb FILE --out DIR"


def shipped_decoder_dir(name: str) -> Path:
    """Folder of the shipped checkpoint of decoder kind ``name``."""
    return model_path("decoder") / name


def load_decoder(path_or_name: str | Path = "mlp", n_units: int | None = None) -> CardDecoder:
    """The shipped decoder ``"mlp" | "ridge" | "kalman" | "gru"``, or the checkpoint folder at a path.

    ``n_units`` (and the bin size) are checked against the card; a mismatch raises
    :class:`~jenkins_env.errors.CheckpointError` saying what differs.
    """
    name = str(path_or_name)
    if name in DECODERS:
        directory = shipped_decoder_dir(name)
        if not (directory / CARD_FILE).is_file():
            raise CheckpointError(
                f"the shipped {name} decoder is missing from {directory}; train one with "
                f"`{TRAIN_HINT}` and load DIR/{name}"
            )
    else:
        directory = Path(path_or_name)
        if not directory.is_dir():
            raise CheckpointError(
                f"no decoder checkpoint at {directory}: give a folder written by `{TRAIN_HINT}` "
                f"({', '.join('DIR/' + kind for kind in DECODERS)}) or one of the names "
                f"{', '.join(DECODERS)}"
            )
        inside = [kind for kind in DECODERS if (directory / kind / CARD_FILE).is_file()]
        if not (directory / CARD_FILE).is_file() and inside:
            raise CheckpointError(
                f"{directory} holds the decoders {', '.join(inside)}; pass one folder, "
                f"e.g. {directory / inside[0]}"
            )
    checkpoint = load_checkpoint(directory, kind="decoder", n_units=n_units, bin_s=BIN_S)
    kind = checkpoint.kind.removeprefix("decoder/")
    if kind not in DECODERS:
        raise CheckpointError(
            f"{directory} holds a {checkpoint.kind!r} model; decoder kinds: {', '.join(DECODERS)}"
        )
    return DECODERS[kind].from_checkpoint(checkpoint)
