"""A velocity Kalman filter after Wu et al. (2003): linear-Gaussian state, counts as observations.

State ``x = [px, py, vx, vy, 1]`` (hand m and m/s; the constant carries the offsets).
Dynamics ``x_t = A x_{t-1} + w``, ``w ~ N(0, W)``; observation ``z = H x_t + q``,
``q ~ N(0, Q)``, where ``z`` is the counts of bin ``t - lag_bins`` (a neural lead of a few
bins, chosen on the validation split; 0 = the current bin). ``A, W`` are fit by least
squares on consecutive training bins within trials, ``H, Q`` by least squares from counts.
A trial starts from the training trials' mean start state and its covariance; until
``lag_bins`` bins of the trial have arrived the filter only predicts. The update uses the
push-through form ``P+ = (I + P M)^-1 P`` with ``M = H' Q^-1 H`` (5 x 5), so a step costs
a 5 x 5 solve, never a ``n_units`` x ``n_units`` one. ``predict`` runs this same filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.constants import BIN_S
from jenkins_env.decoders.base import CardDecoder
from jenkins_env.decoders.windows import check_counts, trial_bounds
from jenkins_env.errors import CheckpointError
from jenkins_env.metrics import r2_score

STATE = ("px", "py", "vx", "vy", "1")
_MATRICES = ("A", "W", "H", "Q", "x0", "P0")


@dataclass(frozen=True)
class KalmanConfig:
    """Candidate neural leads (bins) and the floor added to ``Q``'s diagonal (x its mean)."""

    lags_bins: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    q_floor: float = 1e-3

    def __post_init__(self):
        if not self.lags_bins or min(self.lags_bins) < 0:
            raise ValueError(f"lags_bins must be non-negative bin counts, got {self.lags_bins}")
        if not self.q_floor > 0:
            raise ValueError(f"q_floor must be > 0, got {self.q_floor}")


class KalmanDecoder(CardDecoder):
    """Wu et al. (2003) velocity Kalman filter; ``step`` is one predict + update."""

    kind = "kalman"

    def __init__(self, card: dict, weights: dict[str, torch.Tensor]):
        super().__init__(card)
        n, u = len(STATE), self.n_units
        shapes = {"A": (n, n), "W": (n, n), "H": (u, n), "Q": (u, u), "x0": (n,), "P0": (n, n)}
        have = {name: tuple(weights[name].shape) for name in _MATRICES if name in weights}
        if have != shapes:
            raise CheckpointError(
                f"Kalman matrices {have} do not match the card (n_units={u}); "
                "the checkpoint is damaged: re-train it"
            )
        self._tensors = {name: weights[name].double() for name in _MATRICES}
        m = {name: t.numpy() for name, t in self._tensors.items()}
        self.lag_bins = int(card["lag_bins"])
        self._a, self._w, self._x0, self._p0 = m["A"], m["W"], m["x0"], m["P0"]
        self._ht_qinv = np.linalg.solve(m["Q"], m["H"]).T  # H' Q^-1, (5, U)
        self._info = self._ht_qinv @ m["H"]  # M = H' Q^-1 H
        self._eye = np.eye(n)
        self._history = np.zeros((self.lag_bins + 1, u))
        self.reset()

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> KalmanDecoder:
        return cls(checkpoint.card, checkpoint.weights)

    def weights(self) -> dict[str, torch.Tensor]:
        return dict(self._tensors)

    def reset(self) -> None:
        self._x, self._p = None, None
        self._seen = 0

    def step(self, counts) -> np.ndarray:
        return self._step(self._one_bin(counts))

    def _step(self, counts: np.ndarray) -> np.ndarray:
        if self._x is None:
            x, p = self._x0, self._p0
        else:
            x = self._a @ self._x
            p = self._a @ self._p @ self._a.T + self._w
        self._history[self._seen % len(self._history)] = counts
        if self._seen >= self.lag_bins:
            observed = self._history[(self._seen - self.lag_bins) % len(self._history)]
            p = np.linalg.solve(self._eye + p @ self._info, p)
            p = 0.5 * (p + p.T)
            x = x + p @ (self._ht_qinv @ observed - self._info @ x)
        self._x, self._p = x, p
        self._seen += 1
        return x[2:4].copy()

    def predict(self, counts, trial_starts=None) -> np.ndarray:
        counts, bounds = self._batch(counts, trial_starts)
        out = np.empty((len(counts), 2))
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
            self.reset()
            for t in range(lo, hi):
                out[t] = self._step(counts[t])
        self.reset()
        return out


def _states(position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    return np.column_stack([position, velocity, np.ones(len(position))])


def _fit_matrices(counts, states, bounds, lag: int, q_floor: float) -> dict[str, np.ndarray]:
    starts, ends = bounds[:-1], bounds[1:]
    within = np.ones(len(states), dtype=bool)
    within[ends[ends > 0] - 1] = False  # no transition from a trial's last bin to the next trial
    prev = np.flatnonzero(within[:-1])
    n = len(STATE)
    a = np.eye(n)
    a[:4] = np.linalg.lstsq(states[prev], states[prev + 1, :4], rcond=None)[0].T
    w = np.zeros((n, n))
    w[:4, :4] = np.cov((states[prev + 1] - states[prev] @ a.T)[:, :4], rowvar=False)
    position_in_trial = np.arange(len(states)) - np.repeat(starts, ends - starts)
    observed = np.flatnonzero(position_in_trial >= lag)
    h = np.linalg.lstsq(states[observed], counts[observed - lag], rcond=None)[0].T
    residual = counts[observed - lag] - states[observed] @ h.T
    q = residual.T @ residual / len(observed)
    q += q_floor * max(float(np.mean(np.diag(q))), 1e-12) * np.eye(len(q))
    first = states[starts[ends > starts]]
    p0 = np.zeros((n, n))
    p0[:4, :4] = np.cov(first[:, :4], rowvar=False) if len(first) > 1 else 0.0
    return {"A": a, "W": w, "H": h, "Q": q, "x0": first.mean(axis=0), "P0": p0}


def fit_kalman(
    counts: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    trial_starts,
    config: KalmanConfig = KalmanConfig(),
    validation: tuple | None = None,
) -> KalmanDecoder:
    """Fit the filter on training bins; ``validation`` = ``(counts, velocity, trial_starts)`` picks the lag."""
    counts = check_counts(counts, np.shape(counts)[1], ndim=2)
    bounds = trial_bounds(trial_starts, len(counts))
    states = _states(np.asarray(position, dtype=float), np.asarray(velocity, dtype=float))
    lags = config.lags_bins if validation is not None else config.lags_bins[:1]
    candidates, scores = [], []
    for lag in lags:
        card = {
            "kind": "decoder/kalman",
            "n_units": counts.shape[1],
            "bin_s": BIN_S,
            "state": list(STATE),
            "lag_bins": lag,
            "observation": f"counts of bin t - {lag} (raw counts per bin)",
            "q_floor": config.q_floor,
            "training": {"n_bins": len(counts)},
        }
        matrices = _fit_matrices(counts, states, bounds, lag, config.q_floor)
        decoder = KalmanDecoder(card, {k: torch.from_numpy(v) for k, v in matrices.items()})
        candidates.append(decoder)
        if validation is not None:
            val_counts, val_velocity, val_starts = validation
            scores.append(r2_score(val_velocity, decoder.predict(val_counts, val_starts)))
    best = candidates[int(np.argmax(scores))] if scores else candidates[0]
    if scores:
        best.card["lag_selection"] = {"lags_bins": list(lags), "val_r2": scores}
    return best
