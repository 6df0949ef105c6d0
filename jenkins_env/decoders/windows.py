"""The window of recent bins a decoder reads, shared by the batch and the streaming paths.

Window rule (the same in training, ``predict()`` and ``step()``): the ``W``-bin window that
ends at bin ``t`` holds bins ``t - W + 1 ... t`` of the current episode (a trial, or one
continuous stretch), oldest first; bins before the episode's first bin are **zero spike
counts** (padding). Every bin therefore gets a prediction, from the first bin of an episode
on, exactly as a streaming decoder does after ``reset()``; no window reaches across an
episode's edge. ``W`` is the decoder's ``window_bins`` (its card); ``DECODER_WINDOW_BINS``
(50, the paper's 1 s) is the default of the functions here.

A linear map of the window, ``y_t = b + sum_lag W[lag] @ counts[t - lag]`` (lag 0 = the
current bin), is the first layer of the MLP and the whole ridge decoder. Streaming, it is
kept as an accumulator of future outputs: a new bin adds its contribution at every lag to
the outputs it will reach, so a step touches only the weights of the units that fired,
never the whole window.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.constants import DECODER_WINDOW_BINS

WINDOW_RULE = "zero counts before each episode's (trial's) first bin; every bin is predicted"
"""The window rule in words, as the model cards record it."""

# Contributions are summed over the units that fired only (reading just their rows) when the
# weights are this large; smaller weights are applied as one dense product.
_SPARSE_WEIGHT_BYTES = 256 * 1024


def check_counts(counts, n_units: int, ndim: int) -> np.ndarray:
    """``counts`` as a float array of shape ``(n_units,)`` (ndim 1) or ``(T, n_units)`` (ndim 2).

    Raises ``ValueError`` naming the problem for a wrong shape, NaN/inf or negative counts.
    """
    array = np.asarray(counts)
    want = "(n_units,)" if ndim == 1 else "(T, n_units)"
    if array.ndim != ndim or array.shape[-1] != n_units:
        raise ValueError(
            f"spike counts must have shape {want} with n_units={n_units}, got shape {array.shape}"
        )
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise ValueError(f"spike counts must be real numbers, got dtype {array.dtype}")
    array = array.astype(float, copy=False)
    if not np.all(np.isfinite(array)):
        raise ValueError("spike counts contain NaN or inf; pass finite counts per bin")
    if np.any(array < 0):
        raise ValueError("spike counts must be >= 0")
    return array


def trial_bounds(trial_starts, n_bins: int) -> np.ndarray:
    """Trial boundaries ``[0, s1, ..., n_bins]`` from trial start bins (with or without ``n_bins``).

    ``None`` means one trial. Raises ``ValueError`` unless the starts begin at 0, never
    decrease and stay within ``n_bins``.
    """
    if trial_starts is None:
        return np.array([0, n_bins], dtype=np.int64)
    starts = np.asarray(trial_starts)
    if starts.ndim != 1 or starts.size == 0 or not np.issubdtype(starts.dtype, np.integer):
        raise ValueError(
            f"trial_starts must be a 1-D integer array of bin offsets, got {starts.dtype} {starts.shape}"
        )
    starts = starts.astype(np.int64)
    if starts[0] != 0 or np.any(np.diff(starts) < 0) or starts[-1] > n_bins:
        raise ValueError(
            f"trial_starts must start at 0, never decrease and end at most at n_bins={n_bins}; "
            f"got {starts[:3].tolist()}...{starts[-2:].tolist()}"
        )
    if starts[-1] != n_bins:
        starts = np.append(starts, n_bins)
    return starts


def padded_layout(bounds: np.ndarray, window_bins: int = DECODER_WINDOW_BINS):
    """Where each bin lands when ``window_bins - 1`` zero rows precede every trial.

    Returns ``(n_padded_rows, rows)``: bin ``t`` sits at padded row ``rows[t]``, and its
    window is padded rows ``rows[t] - window_bins + 1 ... rows[t]``.
    """
    pad = window_bins - 1
    n_bins = int(bounds[-1])
    trial_of_bin = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
    rows = np.arange(n_bins) + pad * (trial_of_bin + 1)
    return n_bins + pad * (len(bounds) - 1), rows


def pad_trials(
    values: np.ndarray, bounds: np.ndarray, fill, window_bins: int = DECODER_WINDOW_BINS
):
    """``values (T, U)`` with ``window_bins - 1`` rows of ``fill`` before every trial; plus the rows."""
    n_rows, rows = padded_layout(bounds, window_bins)
    padded = np.empty((n_rows, values.shape[1]), dtype=values.dtype)
    padded[:] = fill
    padded[rows] = values
    return padded, rows


def window_rows(rows: np.ndarray, window_bins: int = DECODER_WINDOW_BINS) -> np.ndarray:
    """Padded-row indices ``(len(rows), window_bins)`` of the windows ending at ``rows``."""
    return rows[:, None] + np.arange(1 - window_bins, 1)


def windowed_linear(counts: np.ndarray, bounds: np.ndarray, weights: np.ndarray, bias: np.ndarray):
    """Batch ``y_t = bias + sum_lag weights[lag] @ counts[t - lag]`` with zero padding per trial.

    ``weights`` is ``(window_bins, U, D)`` indexed by lag (0 = current bin); returns ``(T, D)``.
    """
    window_bins = weights.shape[0]
    padded, rows = pad_trials(counts.astype(weights.dtype), bounds, 0, window_bins)
    out = np.broadcast_to(bias, (len(rows), bias.shape[0])).copy()
    for lag in range(window_bins - 1, -1, -1):  # oldest first, the order streaming adds them
        out += padded[rows - lag] @ weights[lag]
    return out


class StreamingWindowedLinear:
    """The streaming twin of :func:`windowed_linear`: one bin in, one output out."""

    def __init__(self, weights: np.ndarray, bias: np.ndarray):
        window_bins, n_units, n_out = weights.shape
        # Unit-major so that one unit's contributions at every lag are one contiguous row.
        self._per_unit = np.ascontiguousarray(weights.transpose(1, 0, 2)).reshape(n_units, -1)
        self._sparse = self._per_unit.nbytes > _SPARSE_WEIGHT_BYTES
        self._bias = bias.astype(weights.dtype)
        self._window_bins = window_bins
        self._contribution = np.empty(window_bins * n_out, dtype=weights.dtype)
        self._future = np.empty((window_bins, n_out), dtype=weights.dtype)
        self.reset()

    def reset(self) -> None:
        """Start a trial: every bin before this one counts as zero spikes."""
        self._future[:] = self._bias
        self._slot = 0

    def step(self, counts: np.ndarray) -> np.ndarray:
        """Add one bin's counts ``(U,)`` and return the output for this bin ``(D,)``."""
        contribution = self._contribution
        if self._sparse:
            fired = np.flatnonzero(counts)
            weights = self._per_unit[fired]  # reads only the rows of units that fired
            np.dot(counts[fired].astype(weights.dtype), weights, out=contribution)
        else:
            np.dot(counts.astype(self._per_unit.dtype), self._per_unit, out=contribution)
        by_lag = contribution.reshape(self._window_bins, -1)
        slot, tail = self._slot, self._window_bins - self._slot
        self._future[slot:] += by_lag[:tail]
        self._future[:slot] += by_lag[tail:]
        out = self._future[slot].copy()
        self._future[slot] = self._bias
        self._slot = (slot + 1) % self._window_bins
        return out


class StreamingFilteredLinear:
    """:class:`StreamingWindowedLinear` for a first layer that reads the window through
    temporal filters, kept in filter space: per bin, each member's outputs take its units'
    counts through its own ``k`` filters only, so a step costs ``window x H x k`` instead of
    ``window x H`` per fired unit (the unfolded weights of a long window do not fit a cache).

    ``weights`` (M, H_m, k, U): member ``m``'s outputs on its filters' outputs of each unit;
    ``filters`` (M, k, window), oldest bin first; ``bias`` (M * H_m,).
    """

    def __init__(self, weights: np.ndarray, filters: np.ndarray, bias: np.ndarray):
        members, per_member, k, n_units = weights.shape
        self._window_bins = filters.shape[2]
        # Unit-major: one unit's projections for every member and filter are one row.
        self._per_unit = np.ascontiguousarray(weights.transpose(3, 0, 1, 2)).reshape(n_units, -1)
        # by_lag[m, lag, j]: filter j of member m at lag (0 = the newest bin).
        self._by_lag = np.ascontiguousarray(filters[:, :, ::-1].transpose(0, 2, 1))
        self._bias = bias.astype(weights.dtype)
        self._projected = np.empty((members, per_member, self._window_bins, k), weights.dtype)
        self.reset()

    def reset(self) -> None:
        """Start a trial: every bin before this one counts as zero spikes."""
        self._projected[:] = 0
        self._slot = 0

    def step(self, counts: np.ndarray) -> np.ndarray:
        """Add one bin's counts ``(U,)`` and return the output for this bin ``(D,)``."""
        members, per_member, window, k = self._projected.shape
        fired = np.flatnonzero(counts)
        projected = counts[fired].astype(self._per_unit.dtype) @ self._per_unit[fired]
        self._projected[:, :, self._slot, :] = projected.reshape(members, per_member, k)
        # The slot written `lag` bins ago is read through each filter at that lag.
        lags = (self._slot - np.arange(window)) % window
        weights = self._by_lag[:, lags, :].reshape(members, window * k, 1)
        out = np.matmul(self._projected.reshape(members, per_member, window * k), weights)
        self._slot = (self._slot + 1) % window
        return out.reshape(-1) + self._bias
