"""How decodable a session is: the project's ridge filter, fit and scored on its own split.

The ridge (:func:`jenkins_env.decoders.ridge.fit_ridge`, the 1 s Wiener-style filter) is fit
on the training trials of the chronological split and scored (R² of hand velocity, per
component, averaged) on the held-out test trials of each movement kind. The centre-out figure
compares with a Wiener filter on real Jenkins maze reaches (``REAL_MOVE_EPOCH``): a synthetic
session should not be easier to decode than the real one.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.data.session import Session
from jenkins_env.data.splits import split_session
from jenkins_env.data.stats import REAL_MOVE_EPOCH
from jenkins_env.evaluation.metrics import r2_per_dim


def ridge_decodability(session: Session) -> dict:
    """``{"test_r2_by_kind": {kind: R²}, "test_trials_by_kind", "real_..."}`` (see above)."""
    from jenkins_env.decoders.ridge import fit_ridge

    parts = split_session(session)
    train, test = parts["train"], parts["test"]
    ridge = fit_ridge(train.counts, train.velocity, train.trial_starts)
    r2, n = {}, {}
    for kind in np.unique(test.trials.kind):
        part = test.select(np.flatnonzero(test.trials.kind == kind))
        predicted = ridge.predict(part.counts, part.trial_starts)
        r2[str(kind)] = float(r2_per_dim(part.velocity, predicted).mean())
        n[str(kind)] = part.n_trials
    return {
        "decoder": "ridge (jenkins_env.decoders.ridge), fit on the training split",
        "test_r2_by_kind": r2,
        "test_trials_by_kind": n,
        "test_r2_all": float(
            r2_per_dim(test.velocity, ridge.predict(test.counts, test.trial_starts)).mean()
        ),
        "real_jenkins_r2_wiener_filter": REAL_MOVE_EPOCH["velocity_r2_wiener_filter"],
        "real_jenkins_note": REAL_MOVE_EPOCH["velocity_r2_note"],
    }
