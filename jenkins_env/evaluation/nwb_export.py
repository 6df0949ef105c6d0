"""Closed-loop episodes (or generated trajectories) as NWB in the DANDI 000070 layout.

Each episode becomes one trial on a session clock (episodes back to back, ``GAP_S`` apart),
written through the data package's own writer (:func:`jenkins_env.data.writer.write_nwb`), so
the file is what :func:`jenkins_env.data.read_session` reads and what decoders built for the
real data run on unchanged:

- ``units.spike_times``: the observed spike counts, each bin's ``c`` spikes spread evenly
  inside its 20 ms bin (so re-binning gives the counts back exactly);
- ``processing/behavior/Position/Hand``: the leader's end effector (hand space, m), the
  simulated monkey's hand; ``Cursor``: the follower's end effector (the decoded cursor the
  robot shows); ``Eye``: the target (the simulated user fixates it); one sample per bin, at
  the bin centre;
- ``intervals/trials``: start/stop, target presentation, go cue, movement onset (go cue plus
  the reaction time), acquisition (``move_ends_time``), ``task_success``, the target;
- ``processing/closed_loop``: ``intended_velocity`` and ``decoded_velocity`` (m/s, hand
  space), ``cursor`` (the decay filter's position), ``target``, and both arms' end effectors
  in world coordinates, all on the bin centres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jenkins_env.constants import BIN_S

GAP_S = 0.1
"""Time between two exported episodes on the session clock (s)."""

CLOSED_LOOP_MODULE = "closed_loop"


@dataclass
class EpisodeTrace:
    """What one episode generated, one row per 20 ms bin (``T`` bins).

    ``counts`` (T, n_units) int: the spikes the decoder saw in each bin. ``intended`` and
    ``decoded`` (T, 2) m/s (``decoded`` is ``None`` without a decoder). ``leader``,
    ``follower``, ``cursor``, ``target`` (T, 2) m in hand space; ``leader_world`` and
    ``follower_world`` (T, 3) m or ``None``. Event steps count bins from the episode start;
    ``acquired_step`` is ``None`` for a failed episode.
    """

    task: str
    index: int
    seed: int
    counts: np.ndarray
    intended: np.ndarray
    decoded: np.ndarray | None
    leader: np.ndarray
    follower: np.ndarray
    cursor: np.ndarray
    target: np.ndarray
    target_on_step: int
    go_step: int
    move_step: int
    acquired_step: int | None
    success: bool
    leader_world: np.ndarray | None = None
    follower_world: np.ndarray | None = None

    @property
    def n_bins(self) -> int:
        return len(self.counts)


def _spike_trains(traces: list[EpisodeTrace], starts: np.ndarray, n_units: int):
    """Sorted spike times per unit, flat, and the cumulative end index of each unit."""
    per_unit: list[list[np.ndarray]] = [[] for _ in range(n_units)]
    for trace, start in zip(traces, starts, strict=True):
        counts = np.asarray(trace.counts, dtype=np.int64)
        bin_starts = start + np.arange(len(counts)) * BIN_S
        for u in range(n_units):
            c = counts[:, u]
            if not c.any():
                continue
            bins = np.repeat(np.arange(len(c)), c)
            # k-th of c spikes sits at (k + 0.5) / c of the way through its bin
            rank = np.arange(len(bins)) - np.repeat(np.cumsum(c) - c, c)
            per_unit[u].append(bin_starts[bins] + (rank + 0.5) / np.repeat(c, c) * BIN_S)
    trains = [np.concatenate(t) if t else np.zeros(0) for t in per_unit]
    ends = np.cumsum([len(t) for t in trains])
    return np.concatenate(trains), ends


def _synthetic(traces: list[EpisodeTrace], n_units: int, seed: int):
    """The data package's ``Synthetic`` record, filled from the episodes instead of its model."""
    from jenkins_env.data.synth import Conditions, SynthConfig, Synthetic, TrialPlan

    lengths = np.array([t.n_bins for t in traces]) * BIN_S
    starts = GAP_S + np.concatenate([[0.0], np.cumsum(lengths + GAP_S)[:-1]])
    stops = starts + lengths
    # One straight-reach "condition" per distinct final target, as 000070's maze_condition.
    finals = np.round(np.array([t.target[-1] for t in traces]), 6)
    unique, condition = np.unique(finals, axis=0, return_inverse=True)
    conditions = Conditions(
        kind=np.zeros(len(unique), dtype=int),
        side=np.zeros(len(unique), dtype=int),
        angle=np.arctan2(unique[:, 1], unique[:, 0]),
        target=unique,
        via=unique,
        peak_speed=np.zeros(len(unique)),
    )

    def at(step_of):
        return np.array([s + step_of(t) * BIN_S for t, s in zip(traces, starts, strict=True)])

    trials = TrialPlan(
        condition=condition.reshape(-1),
        start=starts,
        target_on=at(lambda t: t.target_on_step),
        go_cue=at(lambda t: t.go_step),
        move_begins=at(lambda t: t.move_step),
        move_ends=at(lambda t: t.n_bins if t.acquired_step is None else t.acquired_step),
        stop=stops,
        return_ends=stops,
        discard=np.zeros(len(traces), dtype=np.uint8),
        success=np.array([t.success for t in traces], dtype=np.uint8),
    )
    timestamps = np.concatenate(
        [s + (np.arange(t.n_bins) + 0.5) * BIN_S for t, s in zip(traces, starts, strict=True)]
    )
    spike_times, spike_index = _spike_trains(traces, starts, n_units)
    return Synthetic(
        config=SynthConfig(n_trials=len(traces), n_units=n_units, seed=seed),
        conditions=conditions,
        trials=trials,
        timestamps=timestamps,
        hand=np.concatenate([t.leader for t in traces]),
        cursor=np.concatenate([t.follower for t in traces]),
        eye=np.concatenate([t.target for t in traces]),
        spike_times=spike_times,
        spike_index=spike_index,
        mean_rates_hz=np.zeros(n_units),
        unit_area=(np.arange(n_units) >= n_units // 2).astype(int),
    )


def _add_closed_loop(path: Path, traces: list[EpisodeTrace]) -> None:
    """Append the velocities, the filter's cursor, the target and the world paths."""
    from pynwb import NWBHDF5IO, TimeSeries
    from pynwb.behavior import SpatialSeries

    with NWBHDF5IO(str(path), mode="a") as io:
        nwb = io.read()
        hand = nwb.processing["behavior"]["Position"]["Hand"]
        module = nwb.create_processing_module(
            name=CLOSED_LOOP_MODULE,
            description="jenkins-env closed loop: intended and decoded velocity, cursor, target",
        )

        def stack(name):
            values = [getattr(t, name) for t in traces]
            return None if any(v is None for v in values) else np.concatenate(values)

        for name, attr, description in (
            ("intended_velocity", "intended", "the simulated user's intended hand velocity"),
            ("decoded_velocity", "decoded", "the decoder's output (the env's action)"),
        ):
            data = stack(attr)
            if data is not None:
                module.add(
                    TimeSeries(
                        name=name, data=data, unit="m/s", timestamps=hand, description=description
                    )
                )
        for name, attr, frame in (
            ("cursor", "cursor", "hand space, centre target at the origin"),
            ("target", "target", "hand space, centre target at the origin"),
            ("leader_ee_world", "leader_world", "MuJoCo world frame"),
            ("follower_ee_world", "follower_world", "MuJoCo world frame"),
        ):
            data = stack(attr)
            if data is not None:
                module.add(
                    SpatialSeries(
                        name=name, data=data, timestamps=hand, reference_frame=frame, unit="meters"
                    )
                )
        io.write(nwb)


def write_episodes(path, traces: list[EpisodeTrace], *, n_units: int, seed: int = 0) -> Path:
    """Write ``traces`` to ``path`` (overwritten) as one NWB session; return the path."""
    from jenkins_env.data.writer import write_nwb

    if not traces:
        raise ValueError("no episodes to write")
    for trace in traces:
        if trace.counts.ndim != 2 or trace.counts.shape[1] != n_units:
            raise ValueError(
                f"episode {trace.index} has counts of shape {trace.counts.shape}; expected (T, {n_units})"
            )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_nwb(path, _synthetic(traces, n_units, seed))
    _add_closed_loop(path, traces)
    return path
