"""The decoder interface: spike counts in, hand velocity (m/s) out, batch or one bin at a time."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol, runtime_checkable

import numpy as np

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.constants import DECODER_WINDOW_BINS
from jenkins_env.decoders.windows import check_counts, trial_bounds


@runtime_checkable
class Decoder(Protocol):
    """What every decoder offers; ``predict`` equals resetting at each trial start and stepping."""

    n_units: int

    def reset(self) -> None:
        """Start a trial: forget every bin seen so far."""

    def step(self, counts) -> np.ndarray:
        """One 20 ms bin of counts ``(n_units,)`` -> hand velocity ``(2,)`` m/s for that bin."""

    def predict(self, counts, trial_starts=None) -> np.ndarray:
        """Counts ``(T, n_units)`` -> velocities ``(T, 2)`` m/s; ``trial_starts`` are bin offsets."""


class CardDecoder(ABC):
    """Shared plumbing of the shipped decoders: the model card, checkpoints and input checks."""

    def __init__(self, card: dict[str, Any]):
        self.card = card
        self.n_units = int(card["n_units"])
        self.window_bins = int(card.get("window_bins", DECODER_WINDOW_BINS))

    def to_checkpoint(self) -> Checkpoint:
        return Checkpoint(card=self.card, weights=self.weights())

    @abstractmethod
    def weights(self) -> dict:
        """The tensors that, with the card, rebuild this decoder."""

    @abstractmethod
    def reset(self) -> None: ...

    @abstractmethod
    def step(self, counts) -> np.ndarray: ...

    @abstractmethod
    def predict(self, counts, trial_starts=None) -> np.ndarray: ...

    def _one_bin(self, counts) -> np.ndarray:
        return check_counts(counts, self.n_units, ndim=1)

    def _batch(self, counts, trial_starts) -> tuple[np.ndarray, np.ndarray]:
        counts = check_counts(counts, self.n_units, ndim=2)
        return counts, trial_bounds(trial_starts, len(counts))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_units={self.n_units})"
