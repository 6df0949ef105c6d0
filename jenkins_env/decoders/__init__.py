"""Decoders from binned spike counts to hand velocity (m/s): the paper's MLP, ridge, Kalman, a GRU.

Every decoder offers ``reset()``, ``step(counts (n_units,)) -> (2,)`` and
``predict(counts (T, n_units), trial_starts) -> (T, 2)``; ``predict`` gives the numbers that
resetting at every trial start and stepping through the bins gives. Load the shipped ones
with ``load_decoder("mlp" | "ridge" | "kalman" | "gru")`` or a trained folder with ``load_decoder(path)``.

Fit on episodes (:class:`Episode`: counts and velocity of one continuous stretch of bins):
``MLPConfig().fit(episodes)`` trains from scratch, ``decoder.fit(episodes)`` refits a fitted
decoder with its own settings (the MLP and the GRU: their readout), ``fit_decoder(anything, episodes)`` says clearly what cannot be
fit (the protocol: :mod:`jenkins_env.decoders.base`).
"""

from jenkins_env.decoders.base import (
    Decoder,
    Episode,
    Fittable,
    StackedEpisodes,
    fit_decoder,
    session_episodes,
    stack_episodes,
)
from jenkins_env.decoders.gru import GRUConfig, GRUDecoder, fit_gru
from jenkins_env.decoders.kalman import KalmanConfig, KalmanDecoder, fit_kalman
from jenkins_env.decoders.loading import DECODERS, load_decoder
from jenkins_env.decoders.mlp import PAPER_MLP, MLPConfig, MLPDecoder, fit_mlp
from jenkins_env.decoders.ridge import RidgeConfig, RidgeDecoder, fit_ridge

__all__ = [
    "DECODERS",
    "Decoder",
    "Episode",
    "Fittable",
    "GRUConfig",
    "GRUDecoder",
    "KalmanConfig",
    "KalmanDecoder",
    "MLPConfig",
    "MLPDecoder",
    "PAPER_MLP",
    "RidgeConfig",
    "RidgeDecoder",
    "StackedEpisodes",
    "fit_decoder",
    "fit_gru",
    "fit_kalman",
    "fit_mlp",
    "fit_ridge",
    "load_decoder",
    "session_episodes",
    "stack_episodes",
]
