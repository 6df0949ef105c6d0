"""Regression metrics shared by the decoder, encoder and closed-loop evaluations."""

from __future__ import annotations

import numpy as np


def r2_per_dim(y_true, y_pred) -> np.ndarray:
    """Coefficient of determination of each output column (sklearn's ``r2_score`` per output).

    A column with zero variance scores 1.0 when predicted exactly and 0.0 otherwise.
    """
    y_true = np.asarray(y_true, dtype=float)
    y_pred = np.asarray(y_pred, dtype=float)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true has shape {y_true.shape} but y_pred has {y_pred.shape}")
    if y_true.ndim == 1:
        y_true, y_pred = y_true[:, None], y_pred[:, None]
    residual = ((y_true - y_pred) ** 2).sum(axis=0)
    total = ((y_true - y_true.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        score = 1.0 - residual / total
    return np.where(total > 0, score, np.where(residual == 0, 1.0, 0.0))


def r2_score(y_true, y_pred) -> float:
    """R² averaged uniformly over output columns, exactly as sklearn's ``r2_score``."""
    return float(np.mean(r2_per_dim(y_true, y_pred)))
