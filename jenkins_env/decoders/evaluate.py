"""A decoder's scores on a session (``jenkins eval decoder``): R² and gain, overall and per kind.

R² is sklearn's ``r2_score`` (per velocity component, averaged uniformly) on hand velocity,
over every bin of the split's trials, with the decoder reset at each trial start; gain is the
least-squares slope of decoded on true velocity (:func:`jenkins_env.evaluation.metrics.velocity_gain`).
Both are also given per movement kind of the trials table (``per_kind``) and per band of
trial speed (``per_speed``: each trial by its median hand speed while moving, over the bins
faster than ``MOVING_M_S``; bands ``SPEED_BANDS_M_S``), since how much of a movement's
velocity can come back out of spikes falls with its speed.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.evaluation.metrics import r2_per_dim, r2_score, velocity_gain

ALL_KINDS = "all"
"""The selection that pools every trial."""

SPEED_BANDS_M_S = (0.0, 0.1, 0.2, 0.35)
"""Lower edges of the speed bands (m/s) of ``per_speed``; the last band is open above."""

MOVING_M_S = 0.02
"""Bins faster than this (m/s) count as moving when a trial's speed is taken."""


def kind_selections(trial_kinds, trial_starts) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per movement kind (and ``all``): the bins of its trials and those trials' starts within them."""
    bounds = np.asarray(trial_starts, dtype=np.int64)
    kinds = np.asarray(trial_kinds).astype(str)
    selections = {}
    for kind in [ALL_KINDS, *sorted(set(kinds.tolist()))]:
        trials = np.arange(len(kinds)) if kind == ALL_KINDS else np.flatnonzero(kinds == kind)
        selections[kind] = trial_rows(bounds, trials)
    return selections


def trial_rows(bounds: np.ndarray, trials) -> tuple[np.ndarray, np.ndarray]:
    """The bins of ``trials`` (trial ``k`` owns ``bounds[k]:bounds[k + 1]``) end to end, and
    those trials' starts within them."""
    pieces = [np.arange(bounds[k], bounds[k + 1]) for k in trials]
    lengths = [len(p) for p in pieces]
    rows = np.concatenate([np.zeros(0, dtype=np.int64), *pieces])
    return rows, np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def evaluate_decoder(decoder, session) -> dict:
    """R² (overall and per axis), gain and their values per movement kind of ``session``."""
    predicted = decoder.predict(session.counts, session.trial_starts)
    per_dim = r2_per_dim(session.velocity, predicted)
    selections = kind_selections(session.trials.kind, session.trial_starts)
    del selections[ALL_KINDS]

    def scores(rows, starts) -> dict:
        return {
            "r2": r2_score(session.velocity[rows], predicted[rows]),
            "gain": velocity_gain(session.velocity[rows], predicted[rows]),
            "n_trials": len(starts) - 1,
            "n_bins": len(rows),
        }

    return {
        "r2": float(per_dim.mean()),
        "r2_xy": {"x": float(per_dim[0]), "y": float(per_dim[1])},
        "gain": velocity_gain(session.velocity, predicted),
        "n_bins": session.n_bins,
        "n_trials": session.n_trials,
        "per_kind": {kind: scores(*selection) for kind, selection in selections.items()},
        "per_speed": {
            band: scores(*selection)
            for band, selection in speed_selections(session.velocity, session.trial_starts).items()
        },
    }


def speed_selections(velocity, trial_starts) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per speed band (``"0.1-0.2 m/s"``; see ``SPEED_BANDS_M_S``) holding trials: their bins
    and those trials' starts within them. A trial's speed is its median speed while moving."""
    bounds = np.asarray(trial_starts, dtype=np.int64)
    speed = np.linalg.norm(np.asarray(velocity), axis=1)
    trial_speed = np.array(
        [_moving_speed(speed[lo:hi]) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]
    )
    band_of = np.searchsorted(SPEED_BANDS_M_S, trial_speed, side="right") - 1
    edges = [*SPEED_BANDS_M_S, None]
    selections = {}
    for b in range(len(SPEED_BANDS_M_S)):
        trials = np.flatnonzero(band_of == b)
        if len(trials):
            name = f"{edges[b]:g}-{edges[b + 1]:g} m/s" if edges[b + 1] else f"{edges[b]:g}+ m/s"
            selections[name] = trial_rows(bounds, trials)
    return selections


def _moving_speed(speed: np.ndarray) -> float:
    moving = speed[speed > MOVING_M_S]
    return float(np.median(moving)) if len(moving) else 0.0
