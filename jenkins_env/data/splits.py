"""The one train / validation / test split every training and evaluation command uses.

Chronological by trial over the session's (valid) trials, in file order: the last 10 % of
trials are the test set, the 10 % before them validation, and the rest training. With ``n``
trials, ``n_test = n_val = max(1, round(0.1 * n))`` (when ``n >= 3``), so no trial is in two
sets and later trials are never used to fit a model scored on earlier ones.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.data.session import Session

HELD_OUT_FRACTION = 0.1


def split_indices(n_trials: int) -> dict[str, np.ndarray]:
    """Trial indices of each part for ``n_trials`` trials in chronological order."""
    if n_trials < 3:
        raise ValueError(f"a train/val/test split needs at least 3 trials, got {n_trials}")
    n_held = max(1, int(round(HELD_OUT_FRACTION * n_trials)))
    n_train = n_trials - 2 * n_held
    order = np.arange(n_trials)
    return {
        "train": order[:n_train],
        "val": order[n_train : n_train + n_held],
        "test": order[n_train + n_held :],
    }


def split_session(session: Session) -> dict[str, Session]:
    """``{"train", "val", "test"}`` Sessions: the chronological split of ``session``'s trials."""
    order = np.argsort(session.trials.start_time, kind="stable")
    return {
        name: session.select(order[rows]) for name, rows in split_indices(session.n_trials).items()
    }
