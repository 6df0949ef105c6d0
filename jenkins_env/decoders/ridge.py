"""Ridge regression (a Wiener filter) on the same 50-bin window as the MLP.

The filter's lag weights are tied in groups of ``lag_group_bins`` bins (default 5, i.e. ten
100 ms groups): the features are each unit's spike count summed over each group, which
keeps the normal equations at ``10 * n_units`` unknowns instead of ``50 * n_units`` (a
9600-unknown solve per fold would cost minutes). Features are standardised for fitting; the
penalty ``alpha`` (per training sample) is chosen by k-fold cross-validation over
chronological blocks of training trials. The fitted filter is expanded to one weight per
lag and unit in raw count units, so ``predict`` and ``step`` share
:func:`~jenkins_env.decoders.windows.windowed_linear` and its streaming twin.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch

from jenkins_env.constants import BIN_S, DECODER_WINDOW_BINS
from jenkins_env.decoders.base import WindowedLinearDecoder, stack_episodes
from jenkins_env.decoders.windows import (
    WINDOW_RULE,
    check_counts,
    pad_trials,
    trial_bounds,
    window_rows,
)
from jenkins_env.errors import CheckpointError


@dataclass(frozen=True)
class RidgeConfig:
    """Lag grouping, cross-validation folds and the penalty grid (per training sample)."""

    lag_group_bins: int = 5
    folds: int = 5
    alphas: tuple[float, ...] = tuple(np.logspace(-4, 1, 11).tolist())

    def __post_init__(self):
        if self.lag_group_bins < 1 or DECODER_WINDOW_BINS % self.lag_group_bins:
            raise ValueError(
                f"lag_group_bins must divide {DECODER_WINDOW_BINS}, got {self.lag_group_bins}"
            )
        if self.folds < 2:
            raise ValueError(f"folds must be >= 2, got {self.folds}")
        if not self.alphas or min(self.alphas) <= 0:
            raise ValueError("alphas must be a non-empty list of positive penalties")

    def fit(self, episodes, validation=None, progress: bool = False) -> RidgeDecoder:
        """A filter fit on ``episodes``; the penalty comes from CV over them (``validation`` unused)."""
        return fit_ridge(*stack_episodes(episodes).arrays(), self)


class RidgeDecoder(WindowedLinearDecoder):
    """A linear filter over the window: ``v_t = b + sum_lag W[lag] @ counts[t - lag]``."""

    kind = "ridge"

    def __init__(self, card: dict, weights: dict[str, torch.Tensor]):
        super().__init__(card)
        group = int(card["lag_group_bins"])
        n_groups = self.window_bins // group
        grouped = weights.get("group_weights")
        bias = weights.get("bias")
        if grouped is None or bias is None or tuple(grouped.shape) != (n_groups, self.n_units, 2):
            raise CheckpointError(
                f"ridge weights do not match the card (n_units={self.n_units}, "
                f"{n_groups} lag groups); the checkpoint is damaged: re-train it"
            )
        self._grouped = grouped.double()
        self._bias_t = bias.double()
        # Window slot s (0 = oldest) is lag window_bins - 1 - s; slots are grouped oldest first.
        group_of_lag = (self.window_bins - 1 - np.arange(self.window_bins)) // group
        by_lag = np.ascontiguousarray(self._grouped.numpy()[group_of_lag])
        self._set_filter(by_lag, self._bias_t.numpy().copy())

    def weights(self) -> dict[str, torch.Tensor]:
        return {"group_weights": self._grouped, "bias": self._bias_t}

    def config(self) -> RidgeConfig:
        cv = self.card["alpha_cv"]
        return RidgeConfig(
            lag_group_bins=int(self.card["lag_group_bins"]),
            folds=int(cv["folds"]),
            alphas=tuple(cv["alphas"]),
        )


def group_features(counts: np.ndarray, bounds: np.ndarray, group: int) -> np.ndarray:
    """Each unit's counts summed over each lag group of each bin's window: ``(T, groups * U)``."""
    padded, rows = pad_trials(counts, bounds, 0.0)
    cumulative = np.concatenate([np.zeros((1, counts.shape[1])), np.cumsum(padded, axis=0)])
    first = window_rows(rows)[:, ::group]  # first padded row of every group, oldest first
    return (cumulative[first + group] - cumulative[first]).reshape(len(rows), -1)


@dataclass
class _Moments:
    """Sums that determine a least-squares fit and its squared error on a block of rows."""

    n: int
    x_sum: np.ndarray
    y_sum: np.ndarray
    xx: np.ndarray
    xy: np.ndarray
    yy: np.ndarray

    @classmethod
    def of(cls, x: np.ndarray, y: np.ndarray) -> _Moments:
        return cls(len(x), x.sum(0), y.sum(0), x.T @ x, x.T @ y, (y * y).sum(0))

    def __add__(self, other: _Moments) -> _Moments:
        return _Moments(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))

    def __sub__(self, other: _Moments) -> _Moments:
        return _Moments(*(getattr(self, f.name) - getattr(other, f.name) for f in fields(self)))

    def squared_error(self, w: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``sum (y - x w - b)^2`` per output column, from the sums alone."""
        return (
            self.yy
            - 2 * np.einsum("fk,fk->k", w, self.xy)
            - 2 * b * self.y_sum
            + ((self.xx @ w) * w).sum(0)
            + 2 * b * (self.x_sum @ w)
            + self.n * b * b
        )

    def total_variation(self) -> np.ndarray:
        return self.yy - self.y_sum**2 / self.n


def _ridge_path(m: _Moments, alphas) -> list[tuple[np.ndarray, np.ndarray]]:
    """Weights and intercepts for every penalty, on standardised features with a free intercept."""
    mean_x, mean_y = m.x_sum / m.n, m.y_sum / m.n
    gram = m.xx - m.n * np.outer(mean_x, mean_x)
    cross = m.xy - m.n * np.outer(mean_x, mean_y)
    scale = np.sqrt(np.maximum(np.diag(gram), 0) / m.n)
    scale = np.where(scale > 0, scale, 1.0)
    eigval, eigvec = np.linalg.eigh(gram / np.outer(scale, scale))
    projected = eigvec.T @ (cross / scale[:, None])
    path = []
    for alpha in alphas:
        w = (eigvec @ (projected / (eigval + alpha * m.n)[:, None])) / scale[:, None]
        path.append((w, mean_y - mean_x @ w))
    return path


def fit_ridge(
    counts: np.ndarray, velocity: np.ndarray, trial_starts, config: RidgeConfig = RidgeConfig()
) -> RidgeDecoder:
    """Fit the filter on ``counts (T, U)``, ``velocity (T, 2)`` m/s in episodes at ``trial_starts``.

    ``alpha`` by CV over ``config.folds`` chronological blocks of episodes.
    """
    counts = check_counts(counts, np.shape(counts)[1], ndim=2)
    velocity = np.asarray(velocity, dtype=float)
    bounds = trial_bounds(trial_starts, len(counts))
    n_trials = len(bounds) - 1
    if n_trials < config.folds:
        raise ValueError(
            f"ridge CV needs at least {config.folds} training episodes (trials), got {n_trials}"
        )
    fold_edges = bounds[np.linspace(0, n_trials, config.folds + 1).round().astype(int)]
    folds = []
    for lo, hi in zip(fold_edges[:-1], fold_edges[1:], strict=True):
        block = bounds[(bounds >= lo) & (bounds <= hi)] - lo
        x = group_features(counts[lo:hi], block, config.lag_group_bins)
        folds.append(_Moments.of(x, velocity[lo:hi]))
    total = sum(folds[1:], start=folds[0])
    scores = np.zeros(len(config.alphas))
    for fold in folds:
        for i, (w, b) in enumerate(_ridge_path(total - fold, config.alphas)):
            scores[i] += np.mean(1 - fold.squared_error(w, b) / fold.total_variation())
    best = int(np.argmax(scores))
    alpha = config.alphas[best]
    w, b = _ridge_path(total, [alpha])[0]
    n_groups = DECODER_WINDOW_BINS // config.lag_group_bins
    card = {
        "kind": "decoder/ridge",
        "n_units": counts.shape[1],
        "bin_s": BIN_S,
        "window_bins": DECODER_WINDOW_BINS,
        "window_rule": WINDOW_RULE,
        "lag_group_bins": config.lag_group_bins,
        "features": "counts summed per unit over lag groups, oldest group first; standardised to fit, "
        "weights stored in raw count units",
        "alpha": alpha,
        "alpha_cv": {
            "folds": config.folds,
            "alphas": list(config.alphas),
            "mean_r2": (scores / config.folds).tolist(),
        },
        "training": {"n_bins": int(total.n), "n_episodes": n_trials},
    }
    weights = {
        "group_weights": torch.from_numpy(w.reshape(n_groups, counts.shape[1], 2).copy()),
        "bias": torch.from_numpy(b.copy()),
    }
    return RidgeDecoder(card, weights)
