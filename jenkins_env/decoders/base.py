"""The decoder interface (spike counts in, hand velocity out) and the fit protocol.

**Running.** Every decoder offers ``reset()``, ``step(counts (n_units,)) -> (2,)`` hand m/s
and ``predict(counts (T, n_units), trial_starts) -> (T, 2)``, which equals resetting at
each trial start and stepping through the bins.

**Fitting.** Training data is a sequence of :class:`Episode`: each one continuous stretch
of 20 ms bins with its spike counts and the hand velocity (m/s) each bin is fit to. No
decoder window and no filter dynamics reach across an episode's edges (a new episode
starts as a ``reset()`` does). Anything with ``fit(episodes, validation=None,
progress=False) -> decoder`` is :class:`Fittable` (``episodes``: a sequence of
:class:`Episode`, or :class:`StackedEpisodes`):

- a decoder's settings fit from scratch: ``MLPConfig(...).fit(episodes)``,
  ``RidgeConfig().fit(episodes)``, ``KalmanConfig().fit(episodes)``, ``GRUConfig().fit(episodes)``;
- a fitted decoder refits with the settings it was trained with (read from its card), on
  new episodes, returning a new decoder and leaving itself unchanged:
  ``load_decoder("ridge").fit(closed_loop_episodes)`` (ridge and Kalman refit from scratch;
  the MLP and the GRU refit their readout on their own features, :func:`refit_readout`).

``validation`` (episodes too) tracks the MLP and the GRU per epoch and chooses the Kalman filter's
neural lag; ridge chooses its penalty by cross-validation over the training episodes.
:func:`fit_decoder` fits anything, with one clear error for what cannot be fit.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from jenkins_env.checkpoint import Checkpoint
from jenkins_env.constants import DECODER_WINDOW_BINS
from jenkins_env.decoders.windows import (
    StreamingWindowedLinear,
    check_counts,
    trial_bounds,
    windowed_linear,
)
from jenkins_env.errors import JenkinsError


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


@dataclass(frozen=True)
class Episode:
    """One continuous stretch of bins to fit on: ``counts (n_bins, n_units)``, ``velocity (n_bins, 2)``.

    ``velocity`` is the hand velocity (m/s) each bin is fit to: the recorded hand, or in
    closed loop the velocity the user intended (e.g. ReFIT's relabelled one).
    """

    counts: np.ndarray
    velocity: np.ndarray

    def __post_init__(self):
        counts = np.asarray(self.counts)
        if counts.ndim != 2 or len(counts) == 0:
            raise ValueError(f"episode counts must be (n_bins >= 1, n_units), got {counts.shape}")
        counts = check_counts(counts, counts.shape[1], ndim=2)
        velocity = np.asarray(self.velocity, dtype=float)
        if velocity.shape != (len(counts), 2):
            raise ValueError(
                f"episode velocity must be ({len(counts)}, 2) hand m/s, one row per bin of "
                f"counts; got {velocity.shape}"
            )
        if not np.all(np.isfinite(velocity)):
            raise ValueError("episode velocity contains NaN or inf")
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "velocity", velocity)

    @property
    def n_bins(self) -> int:
        return len(self.counts)

    @property
    def n_units(self) -> int:
        return self.counts.shape[1]


@dataclass(frozen=True)
class StackedEpisodes:
    """Episodes end to end: ``counts (T, U)``, ``velocity (T, 2)``, ``starts`` bin offsets + ``T``."""

    counts: np.ndarray
    velocity: np.ndarray
    starts: np.ndarray

    @property
    def n_units(self) -> int:
        return self.counts.shape[1]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.counts, self.velocity, self.starts


def session_episodes(session) -> list[Episode]:
    """One :class:`Episode` per trial of a session (anything with ``counts``, ``velocity``, ``trial_starts``)."""
    bounds = trial_bounds(np.asarray(session.trial_starts), len(session.counts))
    return [
        Episode(session.counts[lo:hi], session.velocity[lo:hi])
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
        if hi > lo
    ]


def stack_episodes(episodes, what: str = "episodes") -> StackedEpisodes:
    """Episodes end to end (already stacked ones as they are).

    ``ValueError`` for no episodes, something that is not an :class:`Episode`, or mixed unit
    counts.
    """
    if isinstance(episodes, StackedEpisodes):
        return episodes
    episodes = list(episodes)
    if not episodes:
        raise ValueError(f"{what}: no episodes given; fit needs at least one Episode")
    for i, episode in enumerate(episodes):
        if not isinstance(episode, Episode):
            raise ValueError(
                f"{what}[{i}] is a {type(episode).__name__}, not an Episode(counts, velocity); "
                "build them with jenkins_env.decoders.Episode or session_episodes(session)"
            )
    units = {e.n_units for e in episodes}
    if len(units) > 1:
        raise ValueError(f"{what} mix unit counts {sorted(units)}; every episode needs the same")
    lengths = [e.n_bins for e in episodes]
    return StackedEpisodes(
        counts=np.concatenate([e.counts for e in episodes]),
        velocity=np.concatenate([e.velocity for e in episodes]),
        starts=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
    )


@runtime_checkable
class Fittable(Protocol):
    """Fits a decoder on episodes: a decoder's config (from scratch) or a fitted decoder (refit)."""

    def fit(self, episodes, validation=None, progress: bool = False) -> Decoder:
        """A decoder fit on ``episodes`` (validation episodes optional); ``self`` is unchanged."""


def fit_decoder(fitter, episodes, validation=None, progress: bool = False) -> Decoder:
    """``fitter.fit(episodes, validation, progress)``, or a :class:`JenkinsError` saying what it lacks."""
    if not isinstance(fitter, Fittable):
        name = getattr(fitter, "kind", None) or type(fitter).__name__
        raise JenkinsError(
            f"decoder {name!r} cannot be fit: it lacks a fit(episodes, validation=None, "
            "progress=False) method (the protocol in jenkins_env.decoders.base); the shipped "
            "mlp, ridge, kalman and gru decoders and their configs have one"
        )
    return fitter.fit(episodes, validation=validation, progress=progress)


class CardDecoder(ABC):
    """Shared plumbing of the shipped decoders: the model card, checkpoints, input checks, refit."""

    kind: str

    def __init__(self, card: dict[str, Any]):
        self.card = card
        self.n_units = int(card["n_units"])
        self.window_bins = int(card.get("window_bins", DECODER_WINDOW_BINS))

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint):
        """The decoder a checkpoint holds (every subclass is built from its card and weights)."""
        return cls(checkpoint.card, checkpoint.weights)

    def to_checkpoint(self) -> Checkpoint:
        return Checkpoint(card=self.card, weights=self.weights())

    @abstractmethod
    def weights(self) -> dict:
        """The tensors that, with the card, rebuild this decoder."""

    @abstractmethod
    def config(self):
        """The settings this decoder was fit with (read from its card), ready to ``fit`` again."""

    @abstractmethod
    def reset(self) -> None: ...

    @abstractmethod
    def step(self, counts) -> np.ndarray: ...

    @abstractmethod
    def predict(self, counts, trial_starts=None) -> np.ndarray: ...

    def fit(self, episodes, validation=None, progress: bool = False) -> CardDecoder:
        """A new decoder of this kind and settings fit on ``episodes``; this one is unchanged."""
        stacked = stack_episodes(episodes)
        if stacked.n_units != self.n_units:
            raise ValueError(
                f"the episodes have {stacked.n_units} units but this {self.kind} decoder "
                f"reads {self.n_units}; refit on episodes of the same units"
            )
        return self._refit(stacked, validation, progress)

    def _refit(self, stacked: StackedEpisodes, validation, progress: bool) -> CardDecoder:
        """Fit checked ``stacked`` episodes: by default this decoder's settings from scratch."""
        return self.config().fit(stacked, validation=validation, progress=progress)

    def _one_bin(self, counts) -> np.ndarray:
        return check_counts(counts, self.n_units, ndim=1)

    def _batch(self, counts, trial_starts) -> tuple[np.ndarray, np.ndarray]:
        counts = check_counts(counts, self.n_units, ndim=2)
        return counts, trial_bounds(trial_starts, len(counts))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_units={self.n_units})"


class WindowedLinearDecoder(CardDecoder):
    """A decoder whose first stage is a linear filter over the window of counts.

    ``first = b + sum_lag W[lag] @ counts[t - lag]`` (:func:`windowed_linear` over a batch, its
    streaming twin bin by bin), then ``_head(first)`` is the velocity (the filter itself for
    the ridge decoder, the rest of the network for the MLP). Subclasses set the filter with
    :meth:`_set_filter`.
    """

    def _set_filter(self, by_lag: np.ndarray, bias: np.ndarray, stream=None) -> None:
        """``by_lag`` (window, U, H), lag 0 the newest bin, and ``bias`` (H,); ``stream``: a
        faster streaming twin of them (default: :class:`StreamingWindowedLinear`)."""
        self._by_lag, self._bias = by_lag, bias
        self._stream = stream or StreamingWindowedLinear(by_lag, bias)

    def _head(self, first: np.ndarray) -> np.ndarray:
        return first

    def reset(self) -> None:
        self._stream.reset()

    def step(self, counts) -> np.ndarray:
        return self._head(self._stream.step(self._one_bin(counts)))

    def predict(self, counts, trial_starts=None) -> np.ndarray:
        counts, bounds = self._batch(counts, trial_starts)
        return self._head(windowed_linear(counts, bounds, self._by_lag, self._bias))


def standardisation(counts: np.ndarray, velocity: np.ndarray) -> dict[str, list[float]]:
    """Per-unit count and per-axis velocity mean and std of a training set (a card's
    ``normalisation``); a constant column keeps std 1."""
    count_std, vel_std = counts.std(axis=0), velocity.std(axis=0)
    return {
        "count_mean": counts.mean(axis=0).tolist(),
        "count_std": np.where(count_std > 0, count_std, 1.0).tolist(),
        "velocity_mean": velocity.mean(axis=0).tolist(),
        "velocity_std": np.where(vel_std > 0, vel_std, 1.0).tolist(),
    }


def training_device(name: str):
    """The torch device a network trains on, or ``ValueError`` for a GPU that is not there."""
    import torch

    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda was asked for but torch sees no CUDA device; use cpu")
    return device


READOUT_PENALTY = 1e-3
"""Ridge penalty of a refit readout, relative to the mean variance of the features.

A fitted network (MLP, GRU) refits its readout only (the output layer on its own last
features: the MLP's last hidden layer, the GRU's states), by least squares in closed form,
as ReFIT-KF refits its observation model: deterministic, seconds, and a fit that scales with
its labels, which the refit's speed rule relies on. Fine-tuning every weight of the MLP
instead (2 epochs at a tenth of the learning rate) lost 4-8% of ITR on reach-v2 / reach-v3
whatever the labels, the user's true intention included; the GRU retrained from scratch took
over 15 CPU-minutes a round."""


def refit_readout(features: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(readout (F, 2), bias (2,))`` with ``velocity ~ features @ readout + bias`` (m/s),
    ridge in closed form with :data:`READOUT_PENALTY`; ``features`` (N, F), ``velocity`` (N, 2)."""
    features = np.asarray(features, dtype=float)
    feature_mean, velocity_mean = features.mean(axis=0), velocity.mean(axis=0)
    centred = features - feature_mean
    gram = centred.T @ centred
    penalty = READOUT_PENALTY * np.trace(gram) / len(gram)
    readout = np.linalg.solve(
        gram + penalty * np.eye(len(gram)), centred.T @ (velocity - velocity_mean)
    )
    return readout, velocity_mean - feature_mean @ readout


def readout_refit_card(card: dict, n_bins: int, n_episodes: int) -> dict:
    """A copy of ``card`` recording one more readout refit on ``n_bins`` bins of ``n_episodes``."""
    card = copy.deepcopy(card)
    training = card["training"]
    previous = training.get("readout_refit", {})
    training["readout_refit"] = {
        "penalty": READOUT_PENALTY,
        "times": previous.get("times", 0) + 1,
        "features_fit_on_bins": previous.get("features_fit_on_bins", training["n_bins"]),
    }
    training.update(n_bins=n_bins, n_episodes=n_episodes)  # the readout's data
    return card
