"""What ``jenkins data info`` reports of a session: its shape, trial kinds and statistics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jenkins_env.data.reader import read_session
from jenkins_env.data.stats import (
    EPOCHS,
    REAL_MOVE_EPOCH,
    epoch_session,
    kind_counts,
    session_stats,
)
from jenkins_env.errors import DataError


def summarize_session(path: Path, epoch: str | None = None, decodability: bool = False) -> dict:
    """The session at ``path``: counts of units, trials and bins, and its statistics.

    ``epoch`` (a key of :data:`~jenkins_env.data.stats.EPOCHS`): statistics over that window
    around movement onset only, next to the real Jenkins figures of the window;
    ``decodability``: also the project's ridge's held-out R² per movement kind.
    """
    everything = read_session(path, valid_only=False)
    valid = everything.select(np.flatnonzero(everything.trials.valid))
    trials = everything.trials
    result = {
        "path": path,
        "n_units": everything.n_units,
        "n_trials": everything.n_trials,
        "n_valid_trials": valid.n_trials,
        "duration_s": float(trials.stop_time.max() - trials.start_time.min()),
        "n_bins": valid.n_bins,
        "bin_s": valid.bin_s,
        "fingerprint": valid.fingerprint,
        "trial_kinds": kind_counts(everything),
        "valid_trial_kinds": kind_counts(valid),
    }
    if epoch is None:
        result.update(session_stats(valid))
    else:
        window = epoch_session(valid, EPOCHS[epoch])
        if window.n_bins == 0:
            raise DataError(
                f"{path} has no valid trial with a movement onset (move_begins_time): "
                f"the {epoch!r} epoch is empty; run `jenkins data info` without --epoch"
            )
        window_ms = [round(1000 * t) for t in EPOCHS[epoch]]
        result.update(
            {"epoch": epoch, "epoch_window_ms": window_ms, "epoch_trials": window.n_trials}
        )
        stats = session_stats(window)
        # Undefined inside the window: the hold before target onset and (often) the go cue.
        for name in ("fano_factor_hold", "reaction_time_s"):
            stats.pop(name)
        result.update(stats)
        result["real_jenkins"] = REAL_MOVE_EPOCH
    if decodability:
        from jenkins_env.data.decodability import ridge_decodability

        result["decodability"] = ridge_decodability(valid)
    return result
