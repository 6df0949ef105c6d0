"""Checkpoints with model cards: one folder holds ``weights.pt`` and ``card.json``.

The card records what a researcher needs to trust and reproduce the weights: the model
kind and its hyper-parameters, the data shape it expects (``n_units``, ``bin_s``), the
normalisation statistics, the training data and its fingerprint, the split, metrics,
the exact command and seed, and the package version. :func:`load_checkpoint` refuses
a folder whose card does not match what the caller is going to feed it.
"""

from __future__ import annotations

import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from jenkins_env.errors import CheckpointError

CARD_FILE = "card.json"
WEIGHTS_FILE = "weights.pt"
CARD_FORMAT = 1


@dataclass
class Checkpoint:
    """Weights (a flat dict of tensors) plus the card (a JSON-able dict)."""

    card: dict[str, Any]
    weights: dict[str, torch.Tensor] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return self.card["kind"]


def command_line() -> str:
    """The command that is running, as a user would type it (for the card)."""
    program = Path(sys.argv[0]).name
    return shlex.join(
        ["jenkins" if program in ("jenkins", "__main__.py") else program, *sys.argv[1:]]
    )


def save_checkpoint(directory, checkpoint: Checkpoint) -> Path:
    """Write ``weights.pt`` and ``card.json`` into ``directory``; return the folder."""
    from jenkins_env import __version__

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    card = {"format": CARD_FORMAT, "package_version": __version__, **checkpoint.card}
    torch.save(
        {name: t.detach().cpu() for name, t in checkpoint.weights.items()}, directory / WEIGHTS_FILE
    )
    (directory / CARD_FILE).write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
    return directory


def load_checkpoint(directory, *, kind: str | None = None, **expected) -> Checkpoint:
    """Read a checkpoint folder, check its card, and return it.

    ``kind`` restricts the model kind (e.g. ``"decoder"`` matches ``"decoder/mlp"``);
    every other keyword (``n_units=192``, ``bin_s=0.02``) must equal the card's value.
    """
    directory = Path(directory)
    card_path = directory / CARD_FILE
    weights_path = directory / WEIGHTS_FILE
    if not card_path.is_file() or not weights_path.is_file():
        raise CheckpointError(
            f"{directory} is not a checkpoint: it needs {CARD_FILE} and {WEIGHTS_FILE}. "
            "Train one with `jenkins train decoder` or `jenkins train encoder`."
        )
    try:
        card = json.loads(card_path.read_text())
    except json.JSONDecodeError as exc:
        raise CheckpointError(
            f"{card_path} is not valid JSON ({exc}); re-train or restore the file"
        ) from exc
    if not isinstance(card, dict) or "kind" not in card:
        raise CheckpointError(f"{card_path} has no 'kind'; it was not written by jenkins-env")
    if kind is not None and card["kind"] != kind and not card["kind"].startswith(kind + "/"):
        raise CheckpointError(f"{directory} holds a {card['kind']!r} model, not a {kind!r} one")
    check_card(card, where=str(directory), **expected)
    try:
        weights = torch.load(weights_path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a damaged file
        raise CheckpointError(
            f"{weights_path} cannot be read ({exc}); re-train or restore it"
        ) from exc
    return Checkpoint(card=card, weights=weights)


def check_card(card: dict[str, Any], *, where: str = "checkpoint", **expected) -> None:
    """Raise ``CheckpointError`` naming every field where ``card`` differs from ``expected``."""
    problems = []
    for key, value in expected.items():
        if value is None:
            continue
        have = card.get(key)
        same = (
            abs(have - value) < 1e-9
            if isinstance(value, float) and isinstance(have, (int, float))
            else have == value
        )
        if not same:
            problems.append(f"{key}: the checkpoint expects {have!r}, given {value!r}")
    if problems:
        raise CheckpointError(
            f"{where} does not match its input ({'; '.join(problems)}). "
            "Use a checkpoint trained on data of this shape, or train one with `jenkins train`."
        )
