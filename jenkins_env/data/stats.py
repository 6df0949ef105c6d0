"""Summary statistics of a binned session, to compare synthetic data with what Jenkins shows.

* Rates: each unit's mean rate over the session's bins (Hz), its percentiles, the fraction of
  units under 1 Hz, and the population rate (spikes/s summed over units).
* Fano factor in 100 ms (5-bin) windows, across trials of the same condition: for each
  condition with at least ``MIN_TRIALS_PER_CONDITION`` trials, each window and each unit, the
  across-trial variance and mean of the window count; the factor is sum(variance) / sum(mean)
  (a mean-weighted average of var/mean). "Hold" windows end 0, 100 and 200 ms before target
  onset; "movement" windows start 100, 200 and 300 ms after movement onset (around peak speed).
* Lead: the lag (s) at which a linear read-out of the counts ``lag`` earlier best fits the
  hand velocity (in-sample R² of least squares over 0-200 ms lags); Jenkins units lead the
  hand by about 100 ms.
* Kinematics: the peak hand speed of each trial (median over trials, m/s), the mean speed
  profile aligned to movement onset, the reaction time (go cue to movement onset, s) and the
  reach distance (start to target, m).
* Epochs: :func:`epoch_session` cuts each trial with a movement onset down to the bins whose
  centre lies in a window around it (``EPOCHS``: ``move`` is -250..+450 ms, the window of the
  NLB MC_Maze figures in ``REAL_MOVE_EPOCH``), so the statistics above compare like with like.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from jenkins_env.data.session import NO_EVENT, Session
from jenkins_env.evaluation.metrics import r2_score

FANO_WINDOW_BINS = 5
MIN_TRIALS_PER_CONDITION = 4
HOLD_OFFSETS = (-15, -10, -5)
MOVEMENT_OFFSETS = (5, 10, 15)
PROFILE_BINS = (-5, 30)
LEAD_MAX_ROWS = 20000

EPOCHS = {"move": (-0.25, 0.45)}
"""Named windows around movement onset (s)."""

REAL_MOVE_EPOCH = {
    "source": "NLB MC_Maze_Small (DANDI 000140, Jenkins, 142 units, 75 trials), 20 ms bins, "
    "-250..+450 ms around movement onset",
    "rate_percentiles_hz": {"p10": 0.48, "p25": 1.37, "p50": 3.13, "p75": 6.10, "p90": 9.46},
    "fraction_units_under_1hz": 0.21,
    "peak_speed_m_s": 0.87,
    "reach_distance_m": 0.126,
    "neural_lead_s": 0.08,
    "velocity_r2_wiener_filter": 0.75,
    "velocity_r2_note": "Wiener filter on real MC_Maze reaches (POYO paper's protocol)",
}
"""Jenkins in the ``move`` epoch: the reference the synthetic session is anchored to."""


def unit_rates_hz(session: Session) -> np.ndarray:
    """Each unit's mean rate over the session's bins (Hz)."""
    return session.counts.sum(axis=0) / max(session.duration_s, 1e-12)


def window_counts(
    session: Session, event_bins: np.ndarray, offset: int
) -> tuple[np.ndarray, np.ndarray]:
    """Counts (n_ok, n_units) in the window starting ``offset`` bins after each trial's event.

    Returns the counts and the trial indices whose window lies inside the trial.
    """
    length = np.diff(session.trial_starts)
    first = event_bins + offset
    ok = (event_bins != NO_EVENT) & (first >= 0) & (first + FANO_WINDOW_BINS <= length)
    rows = np.flatnonzero(ok)
    cumulative = np.concatenate([np.zeros((1, session.n_units)), np.cumsum(session.counts, axis=0)])
    a = session.trial_starts[rows] + first[rows]
    return cumulative[a + FANO_WINDOW_BINS] - cumulative[a], rows


def fano_factor(session: Session, event_bins: np.ndarray, offsets) -> float:
    """Across-trial Fano factor of 100 ms counts in the given windows (NaN if undefined)."""
    variance_sum = mean_sum = 0.0
    for offset in offsets:
        counts, rows = window_counts(session, event_bins, offset)
        conditions = session.trials.condition[rows]
        for condition in np.unique(conditions):
            group = counts[conditions == condition]
            if len(group) < MIN_TRIALS_PER_CONDITION:
                continue
            variance_sum += group.var(axis=0, ddof=1).sum()
            mean_sum += group.mean(axis=0).sum()
    return float(variance_sum / mean_sum) if mean_sum > 0 else float("nan")


def speed_profile(session: Session) -> np.ndarray:
    """Mean hand speed (m/s) in bins ``PROFILE_BINS`` around movement onset."""
    speed = np.linalg.norm(session.velocity, axis=1)
    offsets = np.arange(*PROFILE_BINS)
    total = np.zeros(len(offsets))
    n = np.zeros(len(offsets))
    for k in np.flatnonzero(session.trials.move_onset_bin != NO_EVENT):
        index = session.trials.move_onset_bin[k] + offsets
        inside = (index >= 0) & (index < session.trial_starts[k + 1] - session.trial_starts[k])
        total[inside] += speed[session.trial_starts[k] + index[inside]]
        n[inside] += 1
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def neural_lead_s(session: Session, max_lag_bins: int = 10) -> float:
    """Lag (s) of counts before velocity that a linear read-out fits best (see module doc)."""
    counts = session.counts.astype(float)
    bin_in_trial = np.arange(session.n_bins) - np.repeat(
        session.trial_starts[:-1], np.diff(session.trial_starts)
    )
    scores = []
    for lag in range(max_lag_bins + 1):
        rows = np.flatnonzero(bin_in_trial >= lag)
        rows = rows[:: max(1, len(rows) // LEAD_MAX_ROWS)]
        x = np.column_stack([counts[rows - lag], np.ones(len(rows))])
        y = session.velocity[rows]
        coef = np.linalg.solve(x.T @ x + 1e-6 * np.eye(x.shape[1]), x.T @ y)
        scores.append(r2_score(y, x @ coef))
    return float(np.argmax(scores) * session.bin_s)


def epoch_session(session: Session, window_s: tuple[float, float]) -> Session:
    """Each trial with a movement onset cut to the bins whose centre is in ``window_s``.

    Event bins are re-counted from the epoch's first bin (``NO_EVENT`` when outside it); trials
    without a movement onset are left out.
    """
    onset = session.trials.move_onset_bin
    length = np.diff(session.trial_starts)
    first = np.ceil(window_s[0] / session.bin_s - 0.5).astype(int)
    stop = np.ceil(window_s[1] / session.bin_s - 0.5).astype(int)
    rows = np.flatnonzero(onset != NO_EVENT)
    a = np.clip(onset[rows] + first, 0, length[rows])
    b = np.clip(onset[rows] + stop, 0, length[rows])
    rows, a, b = rows[b > a], a[b > a], b[b > a]
    bins = (
        np.concatenate(
            [
                session.trial_starts[k] + np.arange(lo, hi)
                for k, lo, hi in zip(rows, a, b, strict=True)
            ]
        )
        if len(rows)
        else np.zeros(0, dtype=int)
    )
    trials = session.trials.take(rows)
    shifted = {}
    for name in ("target_on_bin", "go_cue_bin", "move_onset_bin"):
        event = getattr(trials, name) - a
        known = (getattr(trials, name) != NO_EVENT) & (event >= 0) & (event < b - a)
        shifted[name] = np.where(known, event, NO_EVENT)
    return Session(
        counts=session.counts[bins],
        velocity=session.velocity[bins],
        position=session.position[bins],
        trial_starts=np.concatenate([[0], np.cumsum(b - a)]).astype(np.int64),
        trials=replace(trials, **shifted),
        bin_s=session.bin_s,
        source=session.source,
    )


def kind_counts(session: Session) -> dict:
    """Trials of each movement kind (``unknown`` for files without the column)."""
    kinds, counts = np.unique(session.trials.kind, return_counts=True)
    return {str(k): int(n) for k, n in zip(kinds, counts, strict=True)}


def session_stats(session: Session) -> dict:
    """The statistics above as a flat JSON-ready dict."""
    rates = unit_rates_hz(session)
    trials = session.trials
    speed = np.linalg.norm(session.velocity, axis=1)
    peaks = np.array(
        [
            speed[session.trial_slice(k)].max()
            for k in range(session.n_trials)
            if session.trial_starts[k + 1] > session.trial_starts[k]
        ]
    )
    timed = (trials.move_onset_bin != NO_EVENT) & (trials.go_cue_bin != NO_EVENT)
    reaction = (trials.move_onset_bin[timed] - trials.go_cue_bin[timed]) * session.bin_s
    start_position = session.position[session.trial_starts[:-1][np.diff(session.trial_starts) > 0]]
    has_bins = np.diff(session.trial_starts) > 0
    distance = np.linalg.norm(trials.target[has_bins] - start_position, axis=1)
    profile = speed_profile(session)
    return {
        "mean_rate_hz": float(rates.mean()),
        "rate_percentiles_hz": {
            f"p{p}": float(np.percentile(rates, p)) for p in (10, 25, 50, 75, 90)
        },
        "fraction_units_under_1hz": float((rates < 1.0).mean()),
        "population_rate_hz": float(rates.sum()),
        "fraction_empty_bins": float((session.counts == 0).mean()),
        "fano_factor_hold": fano_factor(session, trials.target_on_bin, HOLD_OFFSETS),
        "fano_factor_movement": fano_factor(session, trials.move_onset_bin, MOVEMENT_OFFSETS),
        "neural_lead_s": neural_lead_s(session),
        "peak_speed_m_s": float(np.median(peaks)) if peaks.size else float("nan"),
        "reaction_time_s": float(np.median(reaction)) if reaction.size else float("nan"),
        "reach_distance_m": float(np.median(distance)) if distance.size else float("nan"),
        "speed_profile_m_s": {
            "first_bin_from_move_onset": PROFILE_BINS[0],
            "bin_s": session.bin_s,
            "mean_speed": [round(float(v), 4) for v in profile],
        },
    }
