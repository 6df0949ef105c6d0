"""Decoders from binned spike counts to hand velocity (m/s): the paper's MLP, ridge, Kalman.

Every decoder offers ``reset()``, ``step(counts (n_units,)) -> (2,)`` and
``predict(counts (T, n_units), trial_starts) -> (T, 2)``; ``predict`` gives the numbers that
resetting at every trial start and stepping through the bins gives. Load the shipped ones
with ``load_decoder("mlp" | "ridge" | "kalman")`` or a trained folder with ``load_decoder(path)``.
"""

from jenkins_env.decoders.base import Decoder
from jenkins_env.decoders.kalman import KalmanConfig, KalmanDecoder, fit_kalman
from jenkins_env.decoders.loading import DECODERS, load_decoder
from jenkins_env.decoders.mlp import MLPConfig, MLPDecoder, fit_mlp
from jenkins_env.decoders.ridge import RidgeConfig, RidgeDecoder, fit_ridge

__all__ = [
    "DECODERS",
    "Decoder",
    "KalmanConfig",
    "KalmanDecoder",
    "MLPConfig",
    "MLPDecoder",
    "RidgeConfig",
    "RidgeDecoder",
    "fit_kalman",
    "fit_mlp",
    "fit_ridge",
    "load_decoder",
]
