"""Streaming generation with the transformer: a sliding-window key/value cache per stream.

Each step embeds one token, attends over the cached last ``context`` tokens of its stream
and samples the bin's counts; the cost per bin is constant however long the run goes.
"""

from __future__ import annotations

import numpy as np
import torch

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.encoders.base import Encoder
from jenkins_env.encoders.model import RingStepper, SpikeTransformer, model_from_checkpoint
from jenkins_env.encoders.sampling import softmax

KIND = "encoder/transformer"


class TransformerEncoder(Encoder):
    """The paper's autoregressive transformer encoder, streamed over ``n_streams`` streams.

    ``temperature`` divides the logits before the softmax (1 = the trained distribution;
    the card may hold a calibrated value, which is the default).
    """

    def __init__(self, model: SpikeTransformer, card: dict, temperature: float | None = None):
        super().__init__(model.cfg.n_units, card)
        self.model = model.eval()
        self.temperature = float(
            card.get("temperature", 1.0) if temperature is None else temperature
        )
        if not self.temperature > 0:
            raise ValueError(f"temperature must be positive, got {self.temperature}")
        self._device = next(model.parameters()).device
        self._stepper = RingStepper(self.model, 0)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint, temperature: float | None = None):
        return cls(model_from_checkpoint(checkpoint), checkpoint.card, temperature)

    @property
    def context(self) -> int:
        return self.model.cfg.context

    def _reset_all(self, n_streams: int) -> None:
        self._stepper = RingStepper(self.model, n_streams)

    def _reset_some(self, indices: np.ndarray) -> None:
        self._stepper.reset_streams(torch.as_tensor(indices, device=self._device))

    def step_logits(self, prev_counts: np.ndarray, lookahead: np.ndarray) -> np.ndarray:
        """Advance the cache one token and return the logits (n_streams, n_units, 9)."""
        with torch.inference_mode():
            counts = torch.as_tensor(prev_counts, dtype=torch.float32, device=self._device)
            ahead = torch.as_tensor(lookahead, dtype=torch.float32, device=self._device)
            logits = self._stepper.step(counts, ahead)
        return logits.cpu().numpy()

    def _class_probs(self, prev_counts: np.ndarray, lookahead: np.ndarray) -> np.ndarray:
        return softmax(self.step_logits(prev_counts, lookahead), self.temperature)
