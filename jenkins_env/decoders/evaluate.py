"""A decoder's scores on a session (``jenkins eval decoder``): R² and gain, overall and per kind.

R² is sklearn's ``r2_score`` (per velocity component, averaged uniformly) on hand velocity,
over every bin of the split's trials, with the decoder reset at each trial start; gain is the
least-squares slope of decoded on true velocity (:func:`jenkins_env.evaluation.metrics.velocity_gain`).
Both are also given per movement kind of the trials table (``per_kind``).
"""

from __future__ import annotations

import numpy as np

from jenkins_env.evaluation.metrics import r2_per_dim, r2_score, velocity_gain

ALL_KINDS = "all"
"""The selection that pools every trial."""


def kind_selections(trial_kinds, trial_starts) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per movement kind (and ``all``): the bins of its trials and those trials' starts within them."""
    bounds = np.asarray(trial_starts, dtype=np.int64)
    kinds = np.asarray(trial_kinds).astype(str)
    selections = {}
    for kind in [ALL_KINDS, *sorted(set(kinds.tolist()))]:
        trials = np.arange(len(kinds)) if kind == ALL_KINDS else np.flatnonzero(kinds == kind)
        pieces = [np.arange(bounds[k], bounds[k + 1]) for k in trials]
        lengths = [len(p) for p in pieces]
        rows = np.concatenate([np.zeros(0, dtype=np.int64), *pieces])
        selections[kind] = (rows, np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64))
    return selections


def evaluate_decoder(decoder, session) -> dict:
    """R² (overall and per axis), gain and their values per movement kind of ``session``."""
    predicted = decoder.predict(session.counts, session.trial_starts)
    per_dim = r2_per_dim(session.velocity, predicted)
    selections = kind_selections(session.trials.kind, session.trial_starts)
    del selections[ALL_KINDS]
    return {
        "r2": float(per_dim.mean()),
        "r2_xy": {"x": float(per_dim[0]), "y": float(per_dim[1])},
        "gain": velocity_gain(session.velocity, predicted),
        "n_bins": session.n_bins,
        "n_trials": session.n_trials,
        "per_kind": {
            kind: {
                "r2": r2_score(session.velocity[rows], predicted[rows]),
                "gain": velocity_gain(session.velocity[rows], predicted[rows]),
                "n_trials": len(starts) - 1,
                "n_bins": len(rows),
            }
            for kind, (rows, starts) in selections.items()
        },
    }
