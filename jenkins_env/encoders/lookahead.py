"""Look-ahead windows: the planned velocity of each bin and the bins after it."""

from __future__ import annotations

import numpy as np

from jenkins_env.constants import LOOKAHEAD_BINS
from jenkins_env.decoders.windows import trial_bounds


def lookahead_windows(velocity, trial_starts=None, bins: int = LOOKAHEAD_BINS) -> np.ndarray:
    """Windows (T, bins, 2) float32: row ``t`` holds ``velocity[t : t + bins]`` (m/s).

    Past the end of the sequence (or of each segment given by ``trial_starts``, bin offsets
    with or without the total length last, as :func:`~jenkins_env.decoders.windows.trial_bounds`
    reads them) the last velocity is held.
    """
    velocity = np.asarray(velocity, dtype=np.float32)
    if velocity.ndim != 2 or velocity.shape[1] != 2:
        raise ValueError(f"velocity must have shape (T, 2) m/s, got {velocity.shape}")
    starts = trial_bounds(trial_starts, len(velocity))
    out = np.empty((len(velocity), bins, 2), dtype=np.float32)
    offsets = np.arange(bins)
    for start, end in zip(starts[:-1], starts[1:], strict=True):
        if end <= start:
            continue
        rows = np.arange(start, end)[:, None] + offsets[None, :]
        out[start:end] = velocity[np.minimum(rows, end - 1)]
    return out
