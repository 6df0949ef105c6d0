"""The training data of the transformer encoder as token streams, and its teacher-forced metrics.

A :class:`TokenStream` holds a split as (previous counts, 40-bin look-ahead) inputs and
next-bin count classes as targets; ``windows`` cuts training windows from it, a share of them
with the look-ahead held (see :mod:`jenkins_env.train.encoder`). :func:`evaluate` scores a
model teacher-forced; :func:`marginal_loss` is the no-model baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from ..constants import COUNT_CLASSES
from ..encoders.lookahead import lookahead_windows
from ..encoders.model import SpikeTransformer, class_targets


@dataclass
class TokenStream:
    """A split as one stream: inputs and targets for every bin, as tensors."""

    prev_counts: torch.Tensor  # (T, U) counts of the bin before
    lookahead: torch.Tensor  # (T, 40, 2) m/s
    targets: torch.Tensor  # (T, U) class indices
    held_row: int = 0  # the look-ahead row a held window repeats (see ``windows``)

    @classmethod
    def from_arrays(cls, counts, velocity, held_row: int = 0) -> TokenStream:
        counts = torch.as_tensor(np.asarray(counts), dtype=torch.float32)
        prev = torch.cat([torch.zeros_like(counts[:1]), counts[:-1]])
        ahead = torch.as_tensor(lookahead_windows(velocity))
        return cls(prev, ahead, class_targets(counts), held_row)

    def __len__(self) -> int:
        return len(self.targets)

    def windows(self, starts: torch.Tensor, length: int, device, held=None):
        """Inputs and targets of the windows at ``starts``; ``held`` (B,) bool marks windows
        whose look-ahead is one velocity held, as when the future is unknown.

        A held window repeats look-ahead row ``held_row``: the velocity that the bin's counts
        encode (the neural lead, in bins). Then the held look-ahead tells the model everything
        the counts depend on; holding row 0 instead would leave the movement the counts lead
        to predictable only from the counts before, and a model that learns to predict spiking
        from its own spiking excites itself into bursts when it runs on its own samples.
        """
        idx = starts[:, None] + torch.arange(length)
        ahead = self.lookahead[idx]
        if held is not None:
            row = ahead[:, :, self.held_row : self.held_row + 1]
            ahead = torch.where(held[:, None, None, None], row.expand_as(ahead), ahead)
        return (
            self.prev_counts[idx].to(device),
            ahead.to(device),
            self.targets[idx].to(device),
        )


def class_metrics(log_probs: torch.Tensor, targets: torch.Tensor) -> dict:
    """Cross-entropy (nats per unit-bin) and accuracy per true class of log-probs (..., U, 9)."""
    flat = log_probs.reshape(-1, COUNT_CLASSES)
    truth = targets.reshape(-1)
    loss = F.nll_loss(flat, truth).item()
    hit = flat.argmax(-1) == truth
    per_class = {}
    for k in range(COUNT_CLASSES):
        chosen = truth == k
        label = f"{k}+" if k == COUNT_CLASSES - 1 else str(k)
        per_class[label] = float(hit[chosen].float().mean()) if chosen.any() else None
    return {"loss": loss, "accuracy": float(hit.float().mean()), "accuracy_per_class": per_class}


def marginal_log_probs(stream: TokenStream) -> torch.Tensor:
    """Log of each unit's class histogram (U, 9) over ``stream`` (lightly smoothed)."""
    n_units = stream.targets.shape[1]
    flat = (torch.arange(n_units) * COUNT_CLASSES + stream.targets).reshape(-1)
    hist = torch.bincount(flat, minlength=n_units * COUNT_CLASSES).view(n_units, -1) + 0.5
    return (hist / hist.sum(-1, keepdim=True)).log()


def marginal_loss(train: TokenStream, val: TokenStream) -> float:
    """Cross-entropy of each unit's training class histogram on ``val`` (a no-model baseline)."""
    return float(-marginal_log_probs(train).gather(1, val.targets.T).mean())


@torch.no_grad()
def evaluate(model: SpikeTransformer, stream: TokenStream, device, held: bool = False) -> dict:
    """Teacher-forced metrics over consecutive windows of ``2 * context`` bins.

    ``held``: every window's look-ahead is the current velocity held (the console's case).
    """
    model.eval()
    length = 2 * model.cfg.context
    starts = torch.arange(0, len(stream) - length + 1, length)
    logps, targets = [], []
    for chunk in starts.split(64):
        flags = torch.full((len(chunk),), held) if held else None
        prev, ahead, target = stream.windows(chunk, length, device, flags)
        logps.append(torch.log_softmax(model(prev, ahead), -1).cpu())
        targets.append(target.cpu())
    return class_metrics(torch.cat(logps), torch.cat(targets))
