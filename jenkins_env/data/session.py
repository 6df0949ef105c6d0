"""A binned session: spike counts, hand kinematics and per-trial metadata as plain arrays."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

NO_EVENT = -1
"""Bin index (and condition) used when a trial lacks the event (or the column is absent)."""

MOVEMENT_KINDS = ("centre_out", "pursuit", "circle", "figure_eight", "hold", "drift")
"""Trial kinds of the synthetic session (``movement_kind`` column; see ``data.movements``)."""

KIND_COLUMN = "movement_kind"
"""The trials-table column that names each trial's kind (absent from real 000070 files)."""

UNKNOWN_KIND = "unknown"
"""The kind of a trial whose file has no ``movement_kind`` column (real DANDI 000070 files)."""


@dataclass(frozen=True)
class Trials:
    """Per-trial metadata, one row per trial of a :class:`Session`.

    ``index``: row in the file's trials table. ``start_time`` / ``stop_time``: s on the
    session clock. ``target``: (n, 2) m, hand frame. ``target_on_bin``, ``go_cue_bin``,
    ``move_onset_bin``: bins from the trial's first bin (``NO_EVENT`` if unknown).
    ``condition``: the file's ``maze_condition`` (``NO_EVENT`` if absent). ``valid``:
    ``discard_trial == 0`` and ``task_success == 1`` (True where the columns are absent).
    ``kind``: the file's ``movement_kind`` (one of ``MOVEMENT_KINDS``), ``UNKNOWN_KIND`` if absent.
    """

    index: np.ndarray
    start_time: np.ndarray
    stop_time: np.ndarray
    target: np.ndarray
    target_on_bin: np.ndarray
    go_cue_bin: np.ndarray
    move_onset_bin: np.ndarray
    condition: np.ndarray
    valid: np.ndarray
    kind: np.ndarray

    def __len__(self) -> int:
        return len(self.index)

    def take(self, rows) -> Trials:
        rows = np.asarray(rows, dtype=int)
        return Trials(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


@dataclass(frozen=True)
class Session:
    """Spike counts and hand kinematics in ``bin_s`` bins, trial after trial.

    Trial ``k`` owns bins ``trial_starts[k]:trial_starts[k + 1]``; gaps between trials are
    not included. ``counts``: (n_bins, n_units) int64. ``velocity``: (n_bins, 2) m/s, the
    mean hand velocity in each bin. ``position``: (n_bins, 2) m, the mean hand position in
    each bin. ``source``: where the data came from (a path).
    """

    counts: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    trial_starts: np.ndarray
    trials: Trials
    bin_s: float
    source: str
    _fingerprint: list = field(default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        n_bins = len(self.counts)
        if self.counts.ndim != 2:
            raise ValueError(f"counts must be (n_bins, n_units), got shape {self.counts.shape}")
        for name in ("velocity", "position"):
            if getattr(self, name).shape != (n_bins, 2):
                raise ValueError(f"{name} must be ({n_bins}, 2), got {getattr(self, name).shape}")
        if len(self.trial_starts) != len(self.trials) + 1 or self.trial_starts[-1] != n_bins:
            raise ValueError("trial_starts must have n_trials + 1 entries ending at n_bins")

    @property
    def n_units(self) -> int:
        return self.counts.shape[1]

    @property
    def n_trials(self) -> int:
        return len(self.trials)

    @property
    def n_bins(self) -> int:
        return len(self.counts)

    @property
    def duration_s(self) -> float:
        """Time covered by the bins (s), gaps between trials excluded."""
        return self.n_bins * self.bin_s

    @property
    def fingerprint(self) -> str:
        """sha256 (hex) of the binned arrays and ``bin_s``: equal data, equal fingerprint."""
        if not self._fingerprint:
            digest = hashlib.sha256()
            digest.update(repr(float(self.bin_s)).encode())
            for array, dtype in (
                (self.counts, "<i8"),
                (self.velocity, "<f8"),
                (self.position, "<f8"),
                (self.trial_starts, "<i8"),
            ):
                digest.update(np.ascontiguousarray(array, dtype=dtype).tobytes())
            self._fingerprint.append(digest.hexdigest())
        return self._fingerprint[0]

    def described(self) -> dict:
        """What a model card says of a session it was trained on: file name, fingerprint, size."""
        return {
            "file": Path(self.source).name,
            "fingerprint": self.fingerprint,
            "n_units": self.n_units,
            "n_trials": self.n_trials,
            "n_bins": self.n_bins,
        }

    def trial_slice(self, k: int) -> slice:
        return slice(int(self.trial_starts[k]), int(self.trial_starts[k + 1]))

    def select(self, trial_indices) -> Session:
        """A new session holding the given trials (indices into ``trials``), in that order."""
        rows = np.asarray(trial_indices, dtype=int).reshape(-1)
        if rows.size and (rows.min() < -self.n_trials or rows.max() >= self.n_trials):
            raise IndexError(f"trial indices must be in [0, {self.n_trials}), got {rows}")
        rows = rows % max(self.n_trials, 1)
        lengths = np.diff(self.trial_starts)[rows]
        bins = (
            np.concatenate(
                [np.arange(self.trial_starts[k], self.trial_starts[k + 1]) for k in rows]
            )
            if rows.size
            else np.zeros(0, dtype=int)
        )
        return Session(
            counts=self.counts[bins],
            velocity=self.velocity[bins],
            position=self.position[bins],
            trial_starts=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            trials=self.trials.take(rows),
            bin_s=self.bin_s,
            source=self.source,
        )
