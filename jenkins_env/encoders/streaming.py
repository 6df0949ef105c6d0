"""Streaming generation with the transformer: a sliding-window key/value cache per stream.

Each step embeds one token, attends over the cached last ``context`` tokens of its stream
and samples the bin's counts; the cost per bin is constant however long the run goes. The
step runs in numpy on weights taken from the module when the encoder is built
(:mod:`jenkins_env.encoders.ring_stepper`).
"""

from __future__ import annotations

import numpy as np

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.encoders.base import Encoder
from jenkins_env.encoders.model import SpikeTransformer, model_from_checkpoint
from jenkins_env.encoders.ring_stepper import EXP_SAFE_SCORE, FoldedWeights, RingStepper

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
        self._weights = FoldedWeights(self.model)
        self._stepper = RingStepper(self._weights, 1)
        self._shift_logits = self._weights.logit_bound / self.temperature > EXP_SAFE_SCORE
        n_classes = self.model.cfg.count_classes
        self._cdf_rows = np.tril(np.ones((n_classes - 1, n_classes), np.float32))

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint, temperature: float | None = None):
        return cls(model_from_checkpoint(checkpoint), checkpoint.card, temperature)

    @property
    def context(self) -> int:
        return self.model.cfg.context

    def _reset_all(self, n_streams: int) -> None:
        if self._stepper.n_streams == n_streams:
            self._stepper.reset()
        else:
            self._stepper = RingStepper(self._weights, n_streams)

    def _reset_some(self, indices: np.ndarray) -> None:
        self._stepper.reset_streams(indices)

    def step_logits(self, prev_counts: np.ndarray, lookahead: np.ndarray) -> np.ndarray:
        """Advance the cache one token and return the logits (n_streams, n_units, 9) float32."""
        return self._stepper.step(prev_counts, lookahead).copy()

    def _class_probs(self, prev_counts: np.ndarray, lookahead: np.ndarray) -> np.ndarray:
        """Softmax of ``logits / temperature``, float32 in class-major memory (B, U, 9) view."""
        logits = self._stepper.step(prev_counts, lookahead).transpose(0, 2, 1)  # (B, 9, U)
        if self.temperature == 1.0 and not self._shift_logits:  # x * 1 is x: one pass fewer
            scaled = np.exp(logits)
        else:
            scaled = logits * np.float32(1.0 / self.temperature)
            if self._shift_logits:  # only where exp could overflow (see EXP_SAFE_SCORE)
                scaled -= np.maximum.reduce(scaled, axis=1, keepdims=True)
            np.exp(scaled, out=scaled)
        scaled /= np.add.reduce(scaled, axis=1, keepdims=True)
        return scaled.transpose(0, 2, 1)

    def _sample(self, probs: np.ndarray, rngs) -> np.ndarray:
        """Inverse-CDF counts, one uniform per unit per stream, on the class-major ``probs``."""
        cdf = np.matmul(self._cdf_rows, probs.transpose(0, 2, 1))  # (B, 8, U), per stream
        if len(rngs) == 1:
            uniforms = rngs[0].random(self.n_units)[None]
        else:
            uniforms = np.stack([rng.random(self.n_units) for rng in rngs])
        return np.add.reduce(uniforms[:, None, :] >= cdf, axis=1, dtype=np.int64)
