"""BCI metrics: pure functions on arrays of velocities, cursor positions, targets and times.

The regression metrics (:func:`r2_score`, :func:`r2_per_dim`, :func:`velocity_gain`,
:func:`r2_at_best_lag`) score a velocity against another, one row per bin; the decoders, the
encoder's fidelity, the data statistics and the closed loop all use these. This module imports
nothing of the package but its constants, so every layer may use it.

The closed-loop functions take positions in metres, one row per 20 ms step (``dt`` seconds apart), and
returns seconds, metres, bits or bits per second. The definitions follow the cursor-control
literature (Gilja et al. 2012, Nature Neuroscience 15:1752):

- **success**: the cursor stays inside the target (distance to its centre <= radius) for
  ``hold_steps`` consecutive steps, starting at or after the go cue.
- **time to target**: go cue -> first step inside the target.
- **dial-in time**: first entry -> start of the hold that succeeded (0 for a clean reach).
- **acquisition time**: go cue -> start of the successful hold (time to target + dial-in
  time; the hold itself is excluded, as in Gilja et al. 2012). A failed reach's acquisition
  time is the whole time from the go cue to the end of the episode.
- **path efficiency**: straight-line distance from the cursor at the go cue to the cursor at
  acquisition, over the length of the path it travelled between them (1 = straight line).
- **orbiting / overshoot count**: times the cursor left the target after its first entry and
  before the successful hold began (to the end of the episode for a failed reach).
- **index of difficulty**: Fitts' ``log2(1 + D / W)`` bits, ``D`` the distance from the cursor
  at the go cue to the target centre, ``W`` the target width (twice its radius).
- **Fitts ITR**: bits acquired over time spent: the sum of the index of difficulty over
  successful reaches divided by the sum of every reach's acquisition time (failed reaches
  contribute no bits but all their time), in bits/s.
- **decoded-velocity R²**: :func:`r2_score` of the decoded velocity
  against the intended velocity (uniform average over x and y).
- **tracking error** / **time on target** (pursuit tasks): mean cursor-to-target distance,
  and the fraction of steps the cursor is inside the moving target.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from jenkins_env.constants import BIN_S

__all__ = [
    "HoldTimer",
    "ReachMetrics",
    "TrackMetrics",
    "inside_target",
    "hold_start_index",
    "path_efficiency",
    "orbit_count",
    "index_of_difficulty",
    "fitts_itr",
    "reach_metrics",
    "track_metrics",
    "summarize_reaches",
    "summarize_tracks",
    "r2_score",
    "r2_per_dim",
    "velocity_gain",
    "lagged_pairs",
    "r2_at_best_lag",
]


def _positions(cursor) -> np.ndarray:
    cursor = np.asarray(cursor, dtype=float)
    if cursor.ndim != 2 or cursor.shape[0] == 0:
        raise ValueError(f"cursor positions must have shape (T, D) with T >= 1, got {cursor.shape}")
    return cursor


def inside_target(cursor, target, radius: float) -> np.ndarray:
    """Boolean (T,): whether each cursor position is within ``radius`` metres of the target.

    ``target`` is one position (D,) or one per step (T, D).
    """
    cursor = _positions(cursor)
    distance = np.linalg.norm(cursor - np.asarray(target, dtype=float), axis=-1)
    return distance <= radius


class HoldTimer:
    """The one success definition: ``hold_steps`` consecutive steps inside the target.

    Fed one step at a time (the envs judge their tasks with it as they run); leaving the
    target restarts the hold.
    """

    def __init__(self, hold_steps: int):
        if hold_steps < 1:
            raise ValueError(f"hold_steps must be at least 1, got {hold_steps}")
        self.hold_steps = int(hold_steps)
        self.run = 0

    def update(self, inside: bool) -> bool:
        """Record one step; True when the hold is complete (on this step or before it)."""
        self.run = self.run + 1 if inside else 0
        return self.run >= self.hold_steps


def hold_start_index(inside, hold_steps: int, start: int = 0) -> int | None:
    """First step ``i >= start`` with ``inside[i : i + hold_steps]`` all true, or ``None``."""
    timer = HoldTimer(hold_steps)
    for i in range(start, len(inside)):
        if timer.update(bool(inside[i])):
            return i - hold_steps + 1
    return None


def path_efficiency(cursor, start: int = 0, end: int | None = None) -> float:
    """Straight-line distance over path length between steps ``start`` and ``end`` (inclusive).

    1.0 for a straight path; NaN when the cursor did not move.
    """
    cursor = _positions(cursor)
    end = len(cursor) - 1 if end is None else end
    segment = cursor[start : end + 1]
    length = float(np.linalg.norm(np.diff(segment, axis=0), axis=1).sum())
    if length == 0.0:
        return math.nan
    return float(np.linalg.norm(segment[-1] - segment[0])) / length


def orbit_count(inside, first: int, last: int) -> int:
    """Number of exits from the target (inside -> outside) between steps ``first`` and ``last``."""
    window = np.asarray(inside[first : last + 1], dtype=bool)
    return int(np.count_nonzero(window[:-1] & ~window[1:]))


def index_of_difficulty(distance_m: float, width_m: float) -> float:
    """Fitts' index of difficulty ``log2(1 + D / W)`` in bits (Gilja et al. 2012)."""
    if width_m <= 0:
        raise ValueError(f"target width must be positive, got {width_m} m")
    return math.log2(1.0 + max(distance_m, 0.0) / width_m)


def fitts_itr(bits, acquisition_times_s) -> float:
    """Information transfer rate (bits/s): total bits acquired over total acquisition time."""
    total_time = float(np.sum(acquisition_times_s))
    return float(np.sum(bits)) / total_time if total_time > 0 else 0.0


@dataclass(frozen=True)
class ReachMetrics:
    """One reach. Times in seconds, distances in metres; NaN where a metric is undefined."""

    success: bool
    time_to_target_s: float
    dial_in_time_s: float
    acquisition_time_s: float
    path_efficiency: float
    orbit_count: int
    index_of_difficulty_bits: float

    @property
    def bits(self) -> float:
        """Bits this reach contributes to the ITR: its index of difficulty if it succeeded."""
        return self.index_of_difficulty_bits if self.success else 0.0

    def to_dict(self) -> dict:
        return asdict(self)


def reach_metrics(
    cursor, target, radius: float, *, hold_steps: int, go_index: int = 0, dt: float = BIN_S
) -> ReachMetrics:
    """The metrics of one reach from the cursor path (T, D), a fixed target (D,) and its radius.

    ``go_index`` is the step of the go cue; ``hold_steps`` the consecutive steps inside the
    target that make a success.
    """
    cursor = _positions(cursor)
    target = np.asarray(target, dtype=float)
    if not 0 <= go_index < len(cursor):
        raise ValueError(f"go_index {go_index} is outside the {len(cursor)}-step path")
    inside = inside_target(cursor, target, radius)
    entries = np.flatnonzero(inside[go_index:])
    first = int(entries[0]) + go_index if entries.size else None
    hold = hold_start_index(inside, hold_steps, go_index)
    distance = float(np.linalg.norm(target - cursor[go_index]))
    difficulty = index_of_difficulty(distance, 2.0 * radius)
    last = len(cursor) - 1
    if hold is None:
        return ReachMetrics(
            success=False,
            time_to_target_s=math.nan if first is None else (first - go_index) * dt,
            dial_in_time_s=math.nan,
            acquisition_time_s=(last - go_index + 1) * dt,
            path_efficiency=math.nan,
            orbit_count=0 if first is None else orbit_count(inside, first, last),
            index_of_difficulty_bits=difficulty,
        )
    return ReachMetrics(
        success=True,
        time_to_target_s=(first - go_index) * dt,
        dial_in_time_s=(hold - first) * dt,
        acquisition_time_s=(hold - go_index) * dt,
        path_efficiency=path_efficiency(cursor, go_index, hold),
        orbit_count=orbit_count(inside, first, hold),
        index_of_difficulty_bits=difficulty,
    )


@dataclass(frozen=True)
class TrackMetrics:
    """One pursuit episode: mean cursor-to-target distance (m) and fraction of steps on target."""

    tracking_error_m: float
    time_on_target: float

    def to_dict(self) -> dict:
        return asdict(self)


def track_metrics(cursor, target, radius: float) -> TrackMetrics:
    """Pursuit metrics from the cursor path (T, D) and the moving target (T, D)."""
    cursor = _positions(cursor)
    target = np.asarray(target, dtype=float)
    if target.shape != cursor.shape:
        raise ValueError(f"target path has shape {target.shape} but the cursor path {cursor.shape}")
    distance = np.linalg.norm(cursor - target, axis=1)
    return TrackMetrics(
        tracking_error_m=float(distance.mean()),
        time_on_target=float(np.mean(distance <= radius)),
    )


def _mean(values) -> float:
    values = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    return float(values.mean()) if values.size else math.nan


def summarize_reaches(reaches: list[ReachMetrics]) -> dict[str, float]:
    """Task-level numbers: success rate, means over the reaches where each is defined, ITR."""
    if not reaches:
        return {}
    return {
        "success_rate": float(np.mean([r.success for r in reaches])),
        "time_to_target_s": _mean(r.time_to_target_s for r in reaches),
        "dial_in_time_s": _mean(r.dial_in_time_s for r in reaches),
        "acquisition_time_s": _mean(r.acquisition_time_s for r in reaches if r.success),
        "path_efficiency": _mean(r.path_efficiency for r in reaches),
        "orbit_count": float(np.mean([r.orbit_count for r in reaches])),
        "itr_bits_per_s": fitts_itr(
            [r.bits for r in reaches], [r.acquisition_time_s for r in reaches]
        ),
    }


def summarize_tracks(tracks: list[TrackMetrics]) -> dict[str, float]:
    """Task-level pursuit numbers: mean tracking error and mean time on target."""
    if not tracks:
        return {}
    return {
        "tracking_error_m": _mean(t.tracking_error_m for t in tracks),
        "time_on_target": _mean(t.time_on_target for t in tracks),
    }


# -- regression metrics: one velocity against another, one row per bin --


def r2_per_dim(y_true, y_pred) -> np.ndarray:
    """Coefficient of determination of each output column (sklearn's ``r2_score`` per output).

    A column with zero variance scores 1.0 when predicted exactly and 0.0 otherwise.
    """
    y_true = np.asarray(y_true, dtype=float)
    y_pred = np.asarray(y_pred, dtype=float)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true has shape {y_true.shape} but y_pred has {y_pred.shape}")
    if y_true.ndim == 1:
        y_true, y_pred = y_true[:, None], y_pred[:, None]
    residual = ((y_true - y_pred) ** 2).sum(axis=0)
    total = ((y_true - y_true.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        score = 1.0 - residual / total
    return np.where(total > 0, score, np.where(residual == 0, 1.0, 0.0))


def r2_score(y_true, y_pred) -> float:
    """R² averaged uniformly over output columns, exactly as sklearn's ``r2_score``."""
    return float(np.mean(r2_per_dim(y_true, y_pred)))


def velocity_gain(y_true, y_pred) -> float:
    """Least-squares slope of decoded on true velocity, pooled over the columns (each centred).

    ``sum (t - mean t)(p - mean p) / sum (t - mean t)^2`` over bins and axes: 1 when the decoded
    velocity has the true one's scale, 0.5 when it moves half as fast; NaN when the true
    velocity does not vary.
    """
    y_true = np.asarray(y_true, dtype=float)
    y_pred = np.asarray(y_pred, dtype=float)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true has shape {y_true.shape} but y_pred has {y_pred.shape}")
    true = y_true - y_true.mean(axis=0)
    pred = y_pred - y_pred.mean(axis=0)
    spread = float((true * true).sum())
    return float((true * pred).sum()) / spread if spread > 0 else float("nan")


def lagged_pairs(n_bins: int, lag_bins: int, trial_starts=None) -> np.ndarray:
    """Bins ``t`` whose bin ``t + lag_bins`` lies in the same trial (``trial_starts``: offsets)."""
    starts = np.asarray([0, n_bins] if trial_starts is None else trial_starts, dtype=np.int64)
    if starts[-1] != n_bins:
        starts = np.append(starts, n_bins)
    pieces = [
        np.arange(lo, max(lo, hi - lag_bins))
        for lo, hi in zip(starts[:-1], starts[1:], strict=True)
    ]
    return np.concatenate([np.zeros(0, dtype=np.int64), *pieces]).astype(np.int64)


def r2_at_best_lag(y_true, y_pred, max_lag_bins: int, trial_starts=None) -> tuple[float, int]:
    """The best R² of ``y_pred[t + lag]`` against ``y_true[t]`` over lags 0..``max_lag_bins``.

    For a prediction that trails the truth (e.g. decoded from spikes that cannot lead the
    movement); pairs never cross a trial's end. Returns ``(r2, lag_bins)``.
    """
    y_true = np.asarray(y_true, dtype=float)
    y_pred = np.asarray(y_pred, dtype=float)
    if max_lag_bins < 0:
        raise ValueError(f"max_lag_bins must be >= 0, got {max_lag_bins}")
    scores = []
    for lag in range(max_lag_bins + 1):
        rows = lagged_pairs(len(y_true), lag, trial_starts)
        scores.append(r2_score(y_true[rows], y_pred[rows + lag]) if rows.size else -np.inf)
    best = int(np.argmax(scores))
    return float(scores[best]), best
