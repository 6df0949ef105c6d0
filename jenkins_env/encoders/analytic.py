"""A velocity-tuned encoder fit by regression: a fast baseline and the fallback encoder.

Each unit's rate in a bin is ``exp(w . features(look-ahead) + b)``: the features are the
normalised planned velocity and speed seen through a few raised-cosine bumps over the 40
look-ahead bins, so every unit gets its own lead. Counts are negative-binomial with a
per-unit dispersion matched to the data (Poisson where the data are not over-dispersed).
The weights come from a ridge-regularised Poisson GLM solved by Newton steps (IRLS).
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.constants import BIN_S, COUNT_CLASSES, LOOKAHEAD_BINS
from jenkins_env.encoders.base import Encoder

KIND = "encoder/analytic"
N_BASIS = 5


def lead_basis(n_basis: int = N_BASIS, bins: int = LOOKAHEAD_BINS) -> np.ndarray:
    """Raised-cosine bumps (n_basis, bins) tiling the look-ahead, each summing to one."""
    return _lead_basis(n_basis, bins).copy()


@functools.cache
def _lead_basis(n_basis: int, bins: int) -> np.ndarray:
    centres = np.linspace(0, bins - 1, n_basis)
    width = (bins - 1) / max(n_basis - 1, 1)
    t = np.arange(bins)[None, :]
    phase = np.clip((t - centres[:, None]) / width * np.pi, -np.pi, np.pi)
    bumps = 0.5 * (1 + np.cos(phase))
    return bumps / bumps.sum(axis=1, keepdims=True)


def tuning_features(lookahead: np.ndarray, velocity_std: np.ndarray) -> np.ndarray:
    """Features (N, 3 * n_basis + 1) of look-aheads (N, 40, 2) m/s; the last column is 1."""
    v = np.asarray(lookahead, dtype=np.float64) / velocity_std
    basis = _lead_basis(N_BASIS, v.shape[1])
    vel = np.einsum("kt,ntd->nkd", basis, v).reshape(len(v), -1)
    speed = basis @ np.linalg.norm(v, axis=2).T
    return np.concatenate([vel, speed.T, np.ones((len(v), 1))], axis=1)


def fit_poisson_glm(x: np.ndarray, y: np.ndarray, ridge: float = 1.0, iterations: int = 12):
    """Weights (units, features) of ``log E[y] = x @ w`` by damped Newton steps.

    ``x`` (T, F) with a constant last column (not penalised), ``y`` (T, U). Each unit's step
    is halved until its penalised log-likelihood does not fall, so strong tuning (large
    rates) cannot make the iteration overshoot.
    """
    n_units = y.shape[1]
    weights = np.zeros((n_units, x.shape[1]))
    weights[:, -1] = np.log(np.maximum(y.mean(axis=0), 1e-3))
    penalty = ridge * np.eye(x.shape[1])
    penalty[-1, -1] = 0.0

    def objective(w):
        eta = np.clip(x @ w.T, -30, 30)
        return (y * eta - np.exp(eta)).sum(axis=0) - 0.5 * np.einsum("uf,fg,ug->u", w, penalty, w)

    current = objective(weights)
    for _ in range(iterations):
        rate = np.exp(np.clip(x @ weights.T, -30, 30))
        gradient = (y - rate).T @ x - weights @ penalty
        step = np.stack(
            [
                np.linalg.solve((x * rate[:, u, None]).T @ x + penalty, gradient[u])
                for u in range(n_units)
            ]
        )
        scale = np.ones(n_units)
        for _ in range(20):
            trial = weights + scale[:, None] * step
            value = objective(trial)
            worse = value < current - 1e-9 * np.abs(current)
            if not worse.any():
                break
            scale[worse] *= 0.5
        weights, current = trial, np.maximum(value, current)
    return weights


def count_class_probs(rate: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Probabilities (..., U, 9) of 0..7 and 8+ spikes, negative-binomial(mean, 1/alpha).

    ``alpha`` (U,) is the over-dispersion (variance = mean + alpha mean^2); 0 gives Poisson.
    """
    probs = np.empty((*rate.shape, COUNT_CLASSES))
    alpha = np.broadcast_to(alpha, rate.shape)
    poisson = alpha < 1e-6
    r = np.where(poisson, 1.0, 1.0 / np.maximum(alpha, 1e-6))
    p_keep = np.where(poisson, 0.0, rate / (r + rate))
    probs[..., 0] = np.where(poisson, np.exp(-rate), (r / (r + rate)) ** r)
    for k in range(COUNT_CLASSES - 2):
        ratio = np.where(poisson, rate / (k + 1), (k + r) / (k + 1) * p_keep)
        probs[..., k + 1] = probs[..., k] * ratio
    probs[..., -1] = np.clip(1.0 - probs[..., :-1].sum(axis=-1), 0.0, 1.0)
    return probs


class CountClassProbs:
    """:func:`count_class_probs` for one ``alpha``: the same bits, in class-major memory.

    The per-unit constants are computed once, and each class is one contiguous row of
    units, so every operation runs over all units at once: the ratio of successive class
    probabilities (``rate / (k + 1)`` for a Poisson unit, ``(k + r) / (k + 1) * p`` for a
    negative-binomial one), their running product in order, and the sum of the first 8
    classes in the order numpy's pairwise sum adds 8 numbers (a test compares the two).
    The result is a (..., U, 9) view of a (9, ..., U) array.
    """

    def __init__(self, alpha: np.ndarray):
        alpha = np.asarray(alpha, dtype=np.float64)
        self.poisson = alpha < 1e-6
        self.r = np.where(self.poisson, 1.0, 1.0 / np.maximum(alpha, 1e-6))
        ks = np.arange(COUNT_CLASSES - 2)
        self.divisors = (ks + 1).astype(np.float64)[:, None, None]
        self.growth = np.stack([(k + self.r) / (k + 1) for k in ks])[:, None]  # (7, 1, U)

    def __call__(self, rate: np.ndarray) -> np.ndarray:
        poisson, r = self.poisson, self.r
        rate = np.asarray(rate, dtype=np.float64).reshape(-1, len(r))
        classes = np.empty((COUNT_CLASSES, *rate.shape))
        classes[0] = np.where(poisson, np.exp(-rate), (r / (r + rate)) ** r)
        p_keep = np.where(poisson, 0.0, rate / (r + rate))
        ratios = classes[1:-1]
        np.multiply(self.growth, p_keep, out=ratios)
        np.divide(rate, self.divisors, out=ratios, where=poisson)
        c = classes
        for k in range(1, COUNT_CLASSES - 1):
            c[k] *= c[k - 1]
        below = ((c[0] + c[1]) + (c[2] + c[3])) + ((c[4] + c[5]) + (c[6] + c[7]))
        np.maximum(np.subtract(1.0, below, out=below), 0.0, out=below)
        np.minimum(below, 1.0, out=c[-1])
        return classes.transpose(1, 2, 0)


def sample_class_major(probs: np.ndarray, rngs) -> np.ndarray:
    """:func:`jenkins_env.encoders.sampling.sample_counts` on a class-major ``probs`` view.

    The same draws and the same comparisons (the running sum over the classes is the
    same sequence of additions), so the same counts, without a per-unit inner loop.
    ``rngs`` is not checked again: :meth:`Encoder.step` checks it before sampling.
    """
    classes = probs.transpose(2, 0, 1)  # (classes, streams, units)
    cdf = np.add.accumulate(classes[:-1], axis=0)
    uniforms = np.stack([rng.random(classes.shape[2]) for rng in rngs])
    return np.add.reduce(uniforms >= cdf, axis=0, dtype=np.int64)


class AnalyticEncoder(Encoder):
    """Velocity-tuned negative-binomial units with a learned look-ahead lead (no history)."""

    def __init__(self, weights: np.ndarray, alpha: np.ndarray, velocity_std, card: dict):
        super().__init__(len(weights), card)
        self.weights = np.asarray(weights, dtype=np.float64)
        self.alpha = np.asarray(alpha, dtype=np.float64)
        self.velocity_std = np.asarray(velocity_std, dtype=np.float64)
        self._class_probs_of = CountClassProbs(self.alpha)

    @classmethod
    def fit(cls, counts, velocity, trial_starts=None, *, ridge: float = 1.0, card=None):
        """Fit to binned counts (T, U) and hand velocity (T, 2) m/s of ``bin_s`` bins."""
        from jenkins_env.encoders.lookahead import lookahead_windows

        counts = np.asarray(counts, dtype=np.float64)
        velocity = np.asarray(velocity, dtype=np.float64)
        if counts.ndim != 2 or len(counts) != len(velocity):
            raise ValueError(
                f"counts (T, U) and velocity (T, 2) must cover the same bins, got {counts.shape} "
                f"and {velocity.shape}"
            )
        velocity_std = velocity.std(axis=0) + 1e-9
        x = tuning_features(lookahead_windows(velocity, trial_starts), velocity_std)
        weights = fit_poisson_glm(x, counts, ridge=ridge)
        rate = np.exp(np.clip(x @ weights.T, -30, 30))
        excess = ((counts - rate) ** 2 - rate).sum(axis=0)
        alpha = np.maximum(excess / np.maximum((rate**2).sum(axis=0), 1e-12), 0.0)
        card = {
            "kind": KIND,
            "n_units": int(counts.shape[1]),
            "bin_s": BIN_S,
            "lookahead_bins": LOOKAHEAD_BINS,
            "n_basis": N_BASIS,
            "ridge": ridge,
            "velocity_std": velocity_std.tolist(),
            **(card or {}),
        }
        return cls(weights, alpha, velocity_std, card)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint):
        w = checkpoint.weights
        return cls(
            w["weights"].numpy(),
            w["alpha"].numpy(),
            checkpoint.card["velocity_std"],
            checkpoint.card,
        )

    def to_checkpoint(self) -> Checkpoint:
        return Checkpoint(
            card=self.card,
            weights={
                "weights": torch.as_tensor(self.weights),
                "alpha": torch.as_tensor(self.alpha),
            },
        )

    def rates(self, lookahead: np.ndarray) -> np.ndarray:
        """Expected counts per bin (N, U) for look-aheads (N, 40, 2) m/s."""
        x = tuning_features(lookahead, self.velocity_std)
        return np.exp(np.clip(x @ self.weights.T, -30, 30))

    def _reset_all(self, n_streams: int) -> None:
        """Nothing to clear: the rates depend on the look-ahead only."""

    def _reset_some(self, indices: np.ndarray) -> None:
        """Nothing to clear: the rates depend on the look-ahead only."""

    def _class_probs(self, prev_counts: np.ndarray, lookahead: np.ndarray) -> np.ndarray:
        return self._class_probs_of(self.rates(lookahead))

    def _sample(self, probs: np.ndarray, rngs) -> np.ndarray:
        return sample_class_major(probs, rngs)
