"""Closed-loop episodes (or generated trajectories) as NWB in the DANDI 000070 layout.

Each episode becomes one trial on a session clock (episodes back to back, ``GAP_S`` apart),
written by the data package's general writer (:func:`jenkins_env.data.writer.write_session`),
so the file is what :func:`jenkins_env.data.read_session` reads and what decoders built for
the real data run on unchanged:

- ``units.spike_times``: the observed spike counts, each bin's ``c`` spikes spread evenly
  inside its 20 ms bin (so re-binning gives the counts back exactly);
- ``processing/behavior/Position/Hand``: the leader's end effector (hand space, m), the
  simulated monkey's hand; ``Cursor``: the follower's end effector (the decoded cursor the
  robot shows); one sample per bin, at the bin centre;
- ``intervals/trials``: start/stop, target presentation, go cue, movement onset (go cue plus
  the reaction time), acquisition (``move_ends_time``), ``task_success``, the final target
  (``hit_target_position``, int16 mm as the Hand's raw unit) and ``maze_condition`` (one per
  distinct final target);
- ``processing/closed_loop``: ``intended_velocity`` and ``decoded_velocity`` (m/s, hand
  space), ``cursor`` (the decay filter's position), ``target``, and both arms' end effectors
  in world coordinates, all on the bin centres.

The identifier and description say what the file is: closed-loop episodes, with the encoder
and decoder when the caller names them.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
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


def _trial_columns(traces: list[EpisodeTrace], starts: np.ndarray) -> dict:
    """The 000070 trial columns the episodes define (times in s, targets in int16 mm)."""
    from jenkins_env.data.writer import millimetres

    def at(step_of):
        return np.array([s + step_of(t) * BIN_S for t, s in zip(traces, starts, strict=True)])

    final = millimetres([t.target[-1] for t in traces])
    condition = np.unique(final, axis=0, return_inverse=True)[1].reshape(-1)
    go_cue, move_begins = at(lambda t: t.go_step), at(lambda t: t.move_step)
    return {
        "start_time": ("Start time of the episode, in seconds", starts),
        "stop_time": ("Stop time of the episode, in seconds", at(lambda t: t.n_bins)),
        "discard_trial": (
            "flag: 1 if the trial should be thrown away",
            np.zeros(len(traces), dtype=np.uint8),
        ),
        "task_success": (
            "whether the episode's target was acquired (reach) or the task succeeded",
            np.array([t.success for t in traces], dtype=np.uint8),
        ),
        "target_presentation_time": ("time the target was shown", at(lambda t: t.target_on_step)),
        "go_cue_time": ("time of go cue", go_cue),
        "move_begins_time": (
            "movement onset: go cue plus the simulated reaction time",
            move_begins,
        ),
        "move_ends_time": (
            "time the target was acquired (the episode end when it was not)",
            at(lambda t: t.n_bins if t.acquired_step is None else t.acquired_step),
        ),
        "reaction_time": ("reaction time (s)", move_begins - go_cue),
        "hit_target_position": ("x,y of the episode's final target (mm, hand space)", final),
        "maze_condition": (
            "condition 1-K: one per distinct final target",
            (condition + 1).astype(np.uint16),
        ),
    }


def _closed_loop_series(traces: list[EpisodeTrace]):
    """The velocities, the filter's cursor, the target and the world paths that every episode has."""
    from jenkins_env.data.writer import Series

    def stack(attr):
        values = [getattr(t, attr) for t in traces]
        return None if any(v is None for v in values) else np.concatenate(values)

    hand_frame = "hand space, centre target at the origin"
    specs = (
        (
            "intended_velocity",
            "intended",
            "m/s",
            "the simulated user's intended hand velocity",
            None,
        ),
        ("decoded_velocity", "decoded", "m/s", "the decoder's output (the env's action)", None),
        ("cursor", "cursor", "meters", "the decay filter's cursor position", hand_frame),
        ("target", "target", "meters", "the target shown at each bin", hand_frame),
        (
            "leader_ee_world",
            "leader_world",
            "meters",
            "the leader's end effector",
            "MuJoCo world frame",
        ),
        (
            "follower_ee_world",
            "follower_world",
            "meters",
            "the follower's end effector",
            "MuJoCo world frame",
        ),
    )
    return [
        Series(name=name, data=data, unit=unit, description=description, reference_frame=frame)
        for name, attr, unit, description, frame in specs
        if (data := stack(attr)) is not None
    ]


def _description(traces: list[EpisodeTrace], encoder: str | None, decoder: str | None) -> str:
    tasks = ", ".join(dict.fromkeys(t.task for t in traces))
    parts = [f"jenkins-env closed-loop episodes (n={len(traces)}; tasks: {tasks})"]
    parts += [
        f"{role} {name}" for role, name in (("encoder", encoder), ("decoder", decoder)) if name
    ]
    return ", ".join(parts)


def write_episodes(
    path,
    traces: list[EpisodeTrace],
    *,
    n_units: int,
    seed: int = 0,
    encoder: str | None = None,
    decoder: str | None = None,
) -> Path:
    """Write ``traces`` to ``path`` (overwritten) as one NWB session; return the path.

    ``seed`` is the episodes' base seed; ``encoder`` and ``decoder`` (names) go into the
    session description.
    """
    from jenkins_env.data.writer import write_session

    if not traces:
        raise ValueError("no episodes to write")
    for trace in traces:
        if trace.counts.ndim != 2 or trace.counts.shape[1] != n_units:
            raise ValueError(
                f"episode {trace.index} has counts of shape {trace.counts.shape}; expected (T, {n_units})"
            )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = np.array([t.n_bins for t in traces]) * BIN_S
    starts = GAP_S + np.concatenate([[0.0], np.cumsum(lengths + GAP_S)[:-1]])
    spike_times, spike_index = _spike_trains(traces, starts, n_units)
    timestamps = np.concatenate(
        [s + (np.arange(t.n_bins) + 0.5) * BIN_S for t, s in zip(traces, starts, strict=True)]
    )
    write_session(
        path,
        identifier=f"jenkins-env-closed-loop-seed{seed}-{uuid.uuid4()}",
        session_description=_description(traces, encoder, decoder),
        spike_times=spike_times,
        spike_index=spike_index,
        # the encoder's units carry no area: half on each array, as Jenkins's 96 + 96
        unit_area=(np.arange(n_units) >= n_units // 2).astype(int),
        observed_until_s=float(starts[-1] + lengths[-1]),
        trials=_trial_columns(traces, starts),
        timestamps=timestamps,
        positions={
            "Hand": np.concatenate([t.leader for t in traces]),
            "Cursor": np.concatenate([t.follower for t in traces]),
        },
        position_descriptions={
            "Hand": "the leader arm's end effector (the simulated hand), one sample per 20 ms bin",
            "Cursor": "the follower arm's end effector (the decoded cursor), one sample per bin",
        },
        reference_frame="hand space, centre target at the origin",
        filtering="encoder spike counts per 20 ms bin, spread evenly inside each bin",
        units_description="spiking the decoder saw: the jenkins-env encoder's output",
        session_start_time=datetime.now(timezone.utc),
        experimenter="jenkins_env.evaluation",
        experiment_description="closed-loop BCI episodes simulated by jenkins-env",
        processing={
            CLOSED_LOOP_MODULE: (
                "jenkins-env closed loop: intended and decoded velocity, cursor, target",
                _closed_loop_series(traces),
            )
        },
    )
    return path
