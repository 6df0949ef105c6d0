"""Read a DANDI 000070 session (or a synthetic one in the same layout) into a binned Session.

Only three parts of the file are read: ``units.spike_times`` (the flat times and the ragged
index, each once), ``intervals/trials`` and ``processing/behavior/Position/Hand``. NLB's files
of the same monkey (MC_Maze, DANDI 000128 and 000138-000140, the train files: the test files
hold no behaviour) read too: their hand is the ``processing/behavior/hand_pos`` TimeSeries and
their trial columns ``move_onset_time`` and ``target_on_time`` stand for 000070's
``move_begins_time`` and ``target_presentation_time`` (``COLUMN_ALIASES``). LFP and the
other acquisition series stay on disk (pynwb opens them lazily and nothing here touches them).

Binning: trial ``k`` is cut into ``floor((stop - start) / bin_s)`` bins ``[start + j * bin_s,
start + (j + 1) * bin_s)``; the tail shorter than a bin is dropped.

Kinematics: the Hand series is converted to metres (its ``unit`` and ``conversion``, plus
``offset``). Velocity is the central finite difference of position against the timestamps
(``numpy.gradient``, second order, first order at the ends) in m/s, averaged over the samples
inside each bin; position is averaged the same way. A bin without samples takes the value
interpolated at its centre. Gaps in tracking (NaN) are filled by linear interpolation first.

Valid trials: ``discard_trial == 0`` and ``task_success == 1`` where those columns exist.

Restarted clocks: some 000070 sessions were recorded in blocks whose clock starts again near
zero, so the trials' start times, the Hand timestamps and every unit's spike times run back at
each block boundary (in file order). :class:`~jenkins_env.data.blocks.RecordingBlocks` finds the
blocks from the trials and moves each block's times (trial columns, Hand samples, spikes) to
follow the previous block's, so no bin mixes two blocks.
A series that runs back a different number of times than the trials is matched to the blocks
by time span (a unit silent through a whole block; warned); a Hand series that does is refused.

Trial kinds: the optional ``movement_kind`` column of the synthetic sessions (real 000070
files lack it; their trials are then of kind ``unknown``).

Targets (assumption, documented because the dataset does not say): ``hit_target_position``
(int16, screen x, y of the target hit) and ``target_positions`` (ragged x, y of every target
shown) are taken to be in the same units as the raw Hand data and are scaled to metres with
the Hand series' factor. The target is ``hit_target_position`` when present, else the last
entry of ``target_positions``, else the hand position in the trial's last bin.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.data.blocks import RecordingBlocks
from jenkins_env.data.session import KIND_COLUMN, NO_EVENT, UNKNOWN_KIND, Session, Trials
from jenkins_env.errors import DataError

UNIT_TO_METRES = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "cm": 1e-2,
    "centimeters": 1e-2,
    "centimetres": 1e-2,
    "mm": 1e-3,
    "millimeters": 1e-3,
    "millimetres": 1e-3,
    "millimeter": 1e-3,
    "millimetre": 1e-3,
    "centimeter": 1e-2,
    "centimetre": 1e-2,
}

SPIKE_READ_BLOCK = 1 << 23
"""Spike times read from disk per slice (values), bounding the reader's peak memory."""

TIME_COLUMNS = (
    "start_time",
    "stop_time",
    "target_presentation_time",
    "go_cue_time",
    "move_begins_time",
)
"""The trial columns read that hold times (s), moved with their trial's recording block."""

HAND_SPAN_LIMIT_M = 2.0
"""A hand (in metres) spanning more than this says the file's unit or conversion is wrong."""

NLB_HAND = "hand_pos"
"""The hand position TimeSeries in ``processing/behavior`` of NLB's MC_Maze files."""

COLUMN_ALIASES = {
    "move_begins_time": "move_onset_time",
    "target_presentation_time": "target_on_time",
}
"""000070 trial column -> its name in NLB's MC_Maze files, read when the first is absent."""

WHAT_TO_DO = (
    "read_session needs an NWB file in the DANDI 000070 layout (or NLB's MC_Maze one); "
    "download one with "
    "`jenkins data fetch` or write a synthetic one with `jenkins data synth --out FILE.nwb`"
)


def read_session(path, bin_s: float = BIN_S, *, valid_only: bool = True) -> Session:
    """Bin the session at ``path`` into ``bin_s`` bins (valid trials only unless told otherwise)."""
    path = Path(path)
    if not (bin_s > 0 and np.isfinite(bin_s)):
        raise ValueError(f"bin_s must be a positive number of seconds, got {bin_s!r}")
    if not path.is_file():
        raise DataError(f"no such file: {path}; {WHAT_TO_DO}")
    from pynwb import NWBHDF5IO

    io = None
    try:
        io = NWBHDF5IO(str(path), mode="r")
        nwb = io.read()
    except Exception as error:  # h5py/hdmf raise many kinds; all mean "not a readable NWB file"
        if io is not None:
            io.close()
        raise DataError(
            f"{path} is not a readable NWB (HDF5) file ({type(error).__name__}: "
            f"{str(error).splitlines()[0][:200] if str(error) else 'no detail'}); {WHAT_TO_DO}"
        ) from None
    try:
        return _read_open(nwb, path, float(bin_s), valid_only)
    finally:
        io.close()


def hand_series(nwb, path):
    """The ``processing/behavior/Position/Hand`` SpatialSeries (or NLB's ``hand_pos``
    TimeSeries), or a DataError naming the gap."""
    behavior = nwb.processing.get("behavior")
    position = None if behavior is None else behavior.data_interfaces.get("Position")
    hand = None if position is None else position.spatial_series.get("Hand")
    if hand is None and behavior is not None:
        hand = behavior.data_interfaces.get(NLB_HAND)
    if hand is None:
        missing = "behavior" if behavior is None else "Position" if position is None else "Hand"
        raise DataError(
            f"{path} has no processing/behavior/Position/Hand (no {missing!r} there) nor NLB's "
            f"processing/behavior/{NLB_HAND}: the hand position is needed for velocity (NLB's "
            f"test files hold none: read the train file); {WHAT_TO_DO}"
        )
    return hand


def unit_in_metres(series) -> float:
    """Metres per one of the series' ``unit`` (1 for metres, 1e-3 for mm, ...)."""
    unit = str(series.unit).strip().lower()
    factor = UNIT_TO_METRES.get(unit)
    if factor is None:
        warnings.warn(
            f"Hand position unit {series.unit!r} is not a length unit; assuming the data times "
            f"conversion ({series.conversion}) is in metres",
            stacklevel=3,
        )
        factor = 1.0
    return factor


def _read_open(nwb, path: Path, bin_s: float, valid_only: bool) -> Session:
    units = nwb.units
    if units is None or "spike_times" not in units.colnames:
        raise DataError(
            f"{path} has no units table with spike_times: there is no spiking to bin; {WHAT_TO_DO}"
        )
    trials_table = nwb.trials
    if trials_table is None or len(trials_table) == 0:
        raise DataError(
            f"{path} has an empty or missing intervals/trials table: nothing to cut into trials; {WHAT_TO_DO}"
        )
    hand = hand_series(nwb, path)

    columns = _trial_columns(trials_table)
    clock = RecordingBlocks.of_trials(columns["start_time"], columns["stop_time"])
    for name in TIME_COLUMNS:
        if name in columns:
            columns[name] = columns[name] + clock.shift_of_trial
    valid = _valid_mask(columns)
    finite = np.isfinite(columns["start_time"]) & np.isfinite(columns["stop_time"])
    with np.errstate(invalid="ignore"):
        one_bin = columns["stop_time"] - columns["start_time"] >= bin_s - 1e-9
    if np.any(finite & ~one_bin):
        warnings.warn(
            f"{path}: {int(np.sum(finite & ~one_bin))} trials end less than one {bin_s * 1000:g} ms"
            " bin after they start (or before) and hold no bin; they are left out",
            stacklevel=3,
        )
    keep = finite & one_bin
    if valid_only:
        keep &= valid
    rows = np.flatnonzero(keep)
    if rows.size == 0:
        raise DataError(
            f"{path} has {len(keep)} trials but none is valid (discard_trial == 0, task_success == 1"
            " and finite start/stop at least one bin apart); pass valid_only=False to read them "
            "anyway"
        )
    start = columns["start_time"][rows]
    n_bins = np.maximum(np.floor((columns["stop_time"][rows] - start) / bin_s + 1e-9), 0).astype(
        np.int64
    )
    trial_starts = np.concatenate([[0], np.cumsum(n_bins)]).astype(np.int64)
    edges, inner = _bin_edges(start, n_bins, bin_s)

    timestamps = np.asarray(hand.get_timestamps()[:], dtype=float)
    raw = np.asarray(hand.data[:], dtype=float)
    if raw.ndim != 2 or raw.shape[1] < 2 or len(raw) != len(timestamps):
        raise DataError(
            f"{path}: the hand series {hand.name!r} must be (N, 2+) with N timestamps, got "
            f"{raw.shape} for {len(timestamps)} timestamps"
        )
    if clock.restarts(timestamps) != clock.n_blocks - 1:
        raise DataError(
            f"{path}: the Hand timestamps restart {clock.restarts(timestamps)} times but the "
            f"trials {clock.n_blocks - 1} times, so its samples cannot be matched to the trials' "
            "recording blocks; the file's clocks disagree and its velocities would be wrong"
        )
    timestamps = clock.place(timestamps)
    if np.any(np.diff(timestamps) < 0):  # jitter in the order, within a block
        order = np.argsort(timestamps, kind="stable")
        timestamps, raw = timestamps[order], raw[order]
    counts = _bin_spikes(units["spike_times"], edges, inner, clock)
    metres = unit_in_metres(hand)
    scale = metres * float(hand.conversion)  # raw value -> metres, offset aside
    hand_m = _fill_gaps(raw[:, :2] * scale + float(hand.offset) * metres, timestamps)
    span = float(np.ptp(hand_m, axis=0).max()) if len(hand_m) else 0.0
    if span > HAND_SPAN_LIMIT_M:
        warnings.warn(
            f"{path}: the hand spans {span:.3g} m with unit {hand.unit!r} and conversion "
            f"{hand.conversion}; a hand reaches within about {HAND_SPAN_LIMIT_M} m, so the file's "
            "unit or conversion is likely wrong (millimetres labelled as metres?)",
            stacklevel=3,
        )
    velocity_samples = np.gradient(hand_m, _spacing(timestamps), axis=0)
    position = _bin_mean(hand_m, timestamps, edges, inner)
    velocity = _bin_mean(velocity_samples, timestamps, edges, inner)

    trials = _trials_metadata(columns, rows, start, bin_s, scale, position, trial_starts, valid)
    return Session(
        counts=counts,
        velocity=velocity,
        position=position,
        trial_starts=trial_starts,
        trials=trials,
        bin_s=bin_s,
        source=str(path),
    )


SCALAR_COLUMNS = (
    "start_time",
    "stop_time",
    "discard_trial",
    "task_success",
    "target_presentation_time",
    "go_cue_time",
    "move_begins_time",
    "maze_condition",
)


def _trial_columns(table) -> dict:
    """The trial columns the reader uses, as float arrays (ragged ones as (values, ends))."""
    out = {}
    for name in SCALAR_COLUMNS:
        stored = name if name in table.colnames else COLUMN_ALIASES.get(name)
        if stored in table.colnames:
            out[name] = np.asarray(table[stored].data[:], dtype=float)
    if "hit_target_position" in table.colnames:
        column = table["hit_target_position"]
        if not hasattr(column, "target"):
            out["hit_target_position"] = np.asarray(column.data[:], dtype=float).reshape(
                len(table), -1
            )
    if KIND_COLUMN in table.colnames:
        out[KIND_COLUMN] = np.array(
            [v.decode() if isinstance(v, bytes) else str(v) for v in table[KIND_COLUMN].data[:]]
        )
    if "target_positions" in table.colnames:
        column = table["target_positions"]
        if hasattr(column, "target"):
            out["target_positions"] = (
                np.asarray(column.target.data[:], dtype=float).reshape(-1, 2),
                np.asarray(column.data[:], dtype=np.int64),
            )
    return out


def _valid_mask(columns: dict) -> np.ndarray:
    valid = np.ones(len(columns["start_time"]), dtype=bool)
    if "discard_trial" in columns:
        valid &= columns["discard_trial"] == 0
    if "task_success" in columns:
        valid &= columns["task_success"] == 1
    return valid


def _bin_edges(start: np.ndarray, n_bins: np.ndarray, bin_s: float):
    """All trials' bin edges, flat, and the mask of edge differences that are real bins."""
    edges = np.concatenate(
        [s + np.arange(n + 1) * bin_s for s, n in zip(start, n_bins, strict=True)]
    )
    inner = np.ones(len(edges) - 1, dtype=bool) if len(edges) else np.zeros(0, dtype=bool)
    ends = np.cumsum(n_bins + 1)[:-1] - 1  # last edge of each trial but the final one
    inner[ends] = False
    return edges, inner


def _bin_spikes(
    spike_times_column, edges: np.ndarray, inner: np.ndarray, clock: RecordingBlocks
) -> np.ndarray:
    """Spike counts (n_bins, n_units): the ragged column read in large contiguous slices."""
    ends = np.asarray(spike_times_column.data[:], dtype=np.int64)
    flat = spike_times_column.target.data
    starts = np.concatenate([[0], ends[:-1]])
    counts = np.zeros((int(inner.sum()), len(ends)), dtype=np.int64)
    unmatched, unplaced = [], []
    unit = 0
    while unit < len(ends):
        last = max(
            unit + 1, int(np.searchsorted(ends, starts[unit] + SPIKE_READ_BLOCK, side="right"))
        )
        block = np.asarray(flat[starts[unit] : ends[last - 1]], dtype=float)
        for u in range(unit, last):
            times = block[starts[u] - starts[unit] : ends[u] - starts[unit]]
            if clock.n_blocks > 1:
                if clock.restarts(times) != clock.n_blocks - 1:
                    unmatched.append(u)
                placed = clock.place(times)
                if placed is None:
                    unplaced.append(u)
                    continue
                times = placed
            if times.size > 1 and np.any(np.diff(times) < 0):
                times = np.sort(times)
            counts[:, u] = np.diff(np.searchsorted(times, edges, side="left"))[inner]
        unit = last
    if unmatched:
        warnings.warn(
            f"the session's clock restarts {clock.n_blocks - 1} times; the spikes of units "
            f"{unmatched} restart a different number of times and were matched to the recording "
            f"blocks by time span{f' ({unplaced} could not be and count no spikes)' if unplaced else ''}",
            stacklevel=4,
        )
    return counts


def _spacing(timestamps: np.ndarray):
    """The sample spacing for ``np.gradient``: a scalar when sampling is uniform (faster)."""
    steps = np.diff(timestamps)
    if steps.size and np.ptp(steps) <= 1e-9 * max(abs(steps[0]), 1e-12):
        return float(steps.mean())
    return timestamps


def _fill_gaps(samples: np.ndarray, timestamps: np.ndarray) -> np.ndarray:
    bad = ~np.isfinite(samples)
    if not bad.any():
        return samples
    samples = samples.copy()
    for d in range(samples.shape[1]):
        good = ~bad[:, d]
        if good.any():
            samples[bad[:, d], d] = np.interp(
                timestamps[bad[:, d]], timestamps[good], samples[good, d]
            )
        else:
            samples[:, d] = 0.0
    return samples


def _bin_mean(
    samples: np.ndarray, timestamps: np.ndarray, edges: np.ndarray, inner: np.ndarray
) -> np.ndarray:
    """Mean of ``samples`` within each bin; interpolated at the bin centre for empty bins."""
    n_bins = int(inner.sum())
    if n_bins == 0:
        return np.zeros((0, samples.shape[1]))
    index = np.searchsorted(timestamps, edges, side="left")
    cumulative = np.concatenate([np.zeros((1, samples.shape[1])), np.cumsum(samples, axis=0)])
    sums = np.diff(cumulative[index], axis=0)[inner]
    n = np.diff(index)[inner]
    centres = ((edges[:-1] + edges[1:]) / 2)[inner]
    out = np.empty((n_bins, samples.shape[1]))
    has = n > 0
    out[has] = sums[has] / n[has, None]
    for d in range(samples.shape[1]):
        out[~has, d] = np.interp(centres[~has], timestamps, samples[:, d])
    return out


def _event_bins(
    columns: dict, name: str, rows: np.ndarray, start: np.ndarray, bin_s: float
) -> np.ndarray:
    if name not in columns:
        return np.full(len(rows), NO_EVENT, dtype=np.int64)
    offset = (columns[name][rows] - start) / bin_s
    out = np.full(len(rows), NO_EVENT, dtype=np.int64)
    known = np.isfinite(offset) & (offset >= 0)
    out[known] = np.floor(offset[known] + 1e-9).astype(np.int64)
    return out


def _trials_metadata(columns, rows, start, bin_s, scale, position, trial_starts, valid) -> Trials:
    n = len(rows)
    last_bin = np.maximum(trial_starts[1:] - 1, 0)
    target = position[last_bin] if len(position) else np.zeros((n, 2))
    if "hit_target_position" in columns and columns["hit_target_position"].shape[1] >= 2:
        target = columns["hit_target_position"][rows, :2] * scale
    elif "target_positions" in columns:
        values, ends = columns["target_positions"]
        has = ends[rows] > np.concatenate([[0], ends[:-1]])[rows]
        target = target.copy()
        target[has] = values[ends[rows][has] - 1] * scale
    condition = (
        np.nan_to_num(columns["maze_condition"][rows], nan=NO_EVENT).astype(np.int64)
        if "maze_condition" in columns
        else np.full(n, NO_EVENT, dtype=np.int64)
    )
    return Trials(
        index=rows.astype(np.int64),
        start_time=start,
        stop_time=columns["stop_time"][rows],
        target=np.asarray(target, dtype=float),
        target_on_bin=_event_bins(columns, "target_presentation_time", rows, start, bin_s),
        go_cue_bin=_event_bins(columns, "go_cue_time", rows, start, bin_s),
        move_onset_bin=_event_bins(columns, "move_begins_time", rows, start, bin_s),
        condition=condition,
        valid=valid[rows],
        kind=columns[KIND_COLUMN][rows] if KIND_COLUMN in columns else np.full(n, UNKNOWN_KIND),
    )
