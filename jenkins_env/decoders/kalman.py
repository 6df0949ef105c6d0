"""A velocity Kalman filter (Wu et al. 2003; velocity-only state as in ReFIT-KF, Gilja 2012).

State ``x = [vx, vy, 1]`` (hand m/s; the constant carries the offsets). Dynamics
``x_t = A x_{t-1} + w``, ``w ~ N(0, W)``; observation ``z = H x_t + q``, ``q ~ N(0, Q)``,
where ``z`` is the counts of bin ``t - lag_bins`` (a neural lead of a few bins, chosen on
validation episodes; 0 = the current bin). ``A, W`` are fit by least squares on consecutive
bins within episodes, ``H, Q`` by least squares from counts. Position is left out of the
state on purpose: fit on centre-out reaches, position rows learn that the hand returns to the
centre (``A`` pulls velocity toward it, ``H`` reads position off the counts), a pull that
fights every hold away from the centre in closed loop. An episode starts from the training
episodes' mean start state and its covariance; until ``lag_bins`` bins of it have arrived
the filter only predicts. The update uses the push-through form ``P+ = (I + P M)^-1 P``
with ``M = H' Q^-1 H``, so a step costs a small solve, never an ``n_units`` x ``n_units``
one. ``predict`` runs this same filter. Checkpoints of the earlier position-velocity filter
(state ``[px, py, vx, vy, 1]``, named in their card) still load and run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from jenkins_env.constants import BIN_S
from jenkins_env.decoders.base import CardDecoder, stack_episodes
from jenkins_env.decoders.windows import check_counts, trial_bounds
from jenkins_env.errors import CheckpointError
from jenkins_env.evaluation.metrics import r2_score

STATE = ("vx", "vy", "1")
_MATRICES = ("A", "W", "H", "Q", "x0", "P0")


@dataclass(frozen=True)
class KalmanConfig:
    """Candidate neural leads (bins; the first is used when no validation is given) and the
    floor added to ``Q``'s diagonal (x its mean)."""

    lags_bins: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    q_floor: float = 1e-3

    def __post_init__(self):
        if not self.lags_bins or min(self.lags_bins) < 0:
            raise ValueError(f"lags_bins must be non-negative bin counts, got {self.lags_bins}")
        if not self.q_floor > 0:
            raise ValueError(f"q_floor must be > 0, got {self.q_floor}")

    def fit(self, episodes, validation=None, progress: bool = False) -> KalmanDecoder:
        """A filter fit on ``episodes``; ``validation`` episodes choose the lag (see :func:`fit_kalman`)."""
        train = stack_episodes(episodes)
        val = None if validation is None else stack_episodes(validation, "validation").arrays()
        return fit_kalman(*train.arrays(), self, val)


class KalmanDecoder(CardDecoder):
    """Velocity Kalman filter; ``step`` is one predict + update."""

    kind = "kalman"

    def __init__(self, card: dict, weights: dict[str, torch.Tensor]):
        super().__init__(card)
        state = list(card.get("state", STATE))
        n, u = len(state), self.n_units
        shapes = {"A": (n, n), "W": (n, n), "H": (u, n), "Q": (u, u), "x0": (n,), "P0": (n, n)}
        have = {name: tuple(weights[name].shape) for name in _MATRICES if name in weights}
        if have != shapes or not {"vx", "vy"} <= set(state):
            raise CheckpointError(
                f"Kalman matrices {have} do not match the card (n_units={u}, state {state}); "
                "the checkpoint is damaged: re-train it"
            )
        self._velocity = [state.index("vx"), state.index("vy")]
        self._tensors = {name: weights[name].double() for name in _MATRICES}
        m = {name: t.numpy() for name, t in self._tensors.items()}
        self.lag_bins = int(card["lag_bins"])
        self._a, self._w, self._x0, self._p0 = m["A"], m["W"], m["x0"], m["P0"]
        self._ht_qinv = np.linalg.solve(m["Q"], m["H"]).T  # H' Q^-1, (n, U)
        self._info = self._ht_qinv @ m["H"]  # M = H' Q^-1 H
        self._eye = np.eye(n)
        self._history = np.zeros((self.lag_bins + 1, u))
        self.reset()

    def weights(self) -> dict[str, torch.Tensor]:
        return dict(self._tensors)

    def config(self) -> KalmanConfig:
        """The fitted lag first (kept when refitting without validation), then the other candidates."""
        candidates = self.card.get("lag_selection", {}).get("lags_bins", [])
        lags = [self.lag_bins, *(lag for lag in candidates if lag != self.lag_bins)]
        return KalmanConfig(lags_bins=tuple(lags), q_floor=float(self.card["q_floor"]))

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
        return x[self._velocity]

    def predict(self, counts, trial_starts=None) -> np.ndarray:
        counts, bounds = self._batch(counts, trial_starts)
        out = np.empty((len(counts), 2))
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
            self.reset()
            for t in range(lo, hi):
                out[t] = self._step(counts[t])
        self.reset()
        return out


def _fit_matrices(counts, velocity, bounds, lag: int, q_floor: float) -> dict[str, np.ndarray]:
    states = np.column_stack([velocity, np.ones(len(velocity))])
    starts, ends = bounds[:-1], bounds[1:]
    within = np.ones(len(states), dtype=bool)
    within[ends[ends > 0] - 1] = False  # no transition from an episode's last bin to the next
    prev = np.flatnonzero(within[:-1])
    position_in_episode = np.arange(len(states)) - np.repeat(starts, ends - starts)
    observed = np.flatnonzero(position_in_episode >= lag)
    if len(prev) < len(STATE) or len(observed) < len(STATE):
        raise ValueError(
            f"the Kalman fit needs at least {len(STATE)} transitions within episodes and bins "
            f"at least {lag} bins into an episode; got {len(prev)} and {len(observed)}"
        )
    n = len(STATE)
    a = np.eye(n)
    a[:2] = np.linalg.lstsq(states[prev], states[prev + 1, :2], rcond=None)[0].T
    w = np.zeros((n, n))
    w[:2, :2] = np.cov((states[prev + 1] - states[prev] @ a.T)[:, :2], rowvar=False)
    h = np.linalg.lstsq(states[observed], counts[observed - lag], rcond=None)[0].T
    residual = counts[observed - lag] - states[observed] @ h.T
    q = residual.T @ residual / len(observed)
    q += q_floor * max(float(np.mean(np.diag(q))), 1e-12) * np.eye(len(q))
    first = states[starts[ends > starts]]
    p0 = np.zeros((n, n))
    p0[:2, :2] = np.cov(first[:, :2], rowvar=False) if len(first) > 1 else 0.0
    return {"A": a, "W": w, "H": h, "Q": q, "x0": first.mean(axis=0), "P0": p0}


def fit_kalman(
    counts: np.ndarray,
    velocity: np.ndarray,
    trial_starts,
    config: KalmanConfig = KalmanConfig(),
    validation: tuple | None = None,
) -> KalmanDecoder:
    """Fit the filter on bins ``counts (T, U)``, ``velocity (T, 2)`` m/s in episodes at ``trial_starts``.

    ``validation`` = ``(counts, velocity, trial_starts)`` picks the lag among
    ``config.lags_bins``; without it the first is used.
    """
    counts = check_counts(counts, np.shape(counts)[1], ndim=2)
    velocity = np.asarray(velocity, dtype=float)
    bounds = trial_bounds(trial_starts, len(counts))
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
            "training": {"n_bins": len(counts), "n_episodes": len(bounds) - 1},
        }
        matrices = _fit_matrices(counts, velocity, bounds, lag, config.q_floor)
        decoder = KalmanDecoder(card, {k: torch.from_numpy(v) for k, v in matrices.items()})
        candidates.append(decoder)
        if validation is not None:
            val_counts, val_velocity, val_starts = validation
            scores.append(r2_score(val_velocity, decoder.predict(val_counts, val_starts)))
    best = candidates[int(np.argmax(scores))] if scores else candidates[0]
    if scores:
        best.card["lag_selection"] = {"lags_bins": list(lags), "val_r2": scores}
    return best
