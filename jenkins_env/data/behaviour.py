"""The behaviour of a synthetic session: which trials, in what order, and the hand between them.

:func:`schedule` interleaves the six movement kinds in shuffled cycles of ``CYCLE``;
:func:`simulate_behaviour` strings the kinds' paths (:mod:`jenkins_env.data.movements`)
together with minimum-jerk transitions into the session's hand, cursor and eye samples and
its :class:`TrialPlan`. The spiking that rides on it is :mod:`jenkins_env.data.synth`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jenkins_env.data import movements
from jenkins_env.data.movements import BEHAVIOUR_HZ, Conditions, min_jerk
from jenkins_env.data.session import MOVEMENT_KINDS

CYCLE = ("centre_out",) * 5 + ("pursuit",) * 2 + ("loop", "hold", "drift")
CYCLE_TRIALS = len(CYCLE)
GAP_S = (0.35, 0.55)
TRANSITION_PEAK_M_S = 0.6


@dataclass(frozen=True)
class TrialPlan:
    """Per-trial times (s, session clock; NaN where a kind lacks the event), kind and flags.

    ``kind`` indexes ``MOVEMENT_KINDS``; ``condition`` is the maze condition (-1 outside the
    centre-out block); ``targets`` holds the (k, 2) m targets shown in each trial.
    """

    kind: np.ndarray
    condition: np.ndarray
    start: np.ndarray
    target_on: np.ndarray
    go_cue: np.ndarray
    move_begins: np.ndarray
    move_ends: np.ndarray
    stop: np.ndarray
    discard: np.ndarray
    success: np.ndarray
    targets: list
    end_position: np.ndarray


def schedule(rng: np.random.Generator, n_trials: int) -> np.ndarray:
    """Kind of each trial (indices into ``MOVEMENT_KINDS``): shuffled cycles of ``CYCLE``."""
    kinds = []
    for cycle in range(-(-n_trials // CYCLE_TRIALS)):
        loop = "circle" if cycle % 2 == 0 else "figure_eight"
        names = [loop if name == "loop" else name for name in CYCLE]
        kinds.extend(MOVEMENT_KINDS.index(names[i]) for i in rng.permutation(CYCLE_TRIALS))
    return np.array(kinds[:n_trials])


def segment(rng, kind: str, conditions: Conditions, start) -> movements.Segment:
    if kind == "centre_out":
        return movements.centre_out(rng, conditions, int(rng.integers(len(conditions.kind))))
    if kind in ("circle", "figure_eight"):
        return movements.loop(rng, kind)
    return getattr(movements, kind)(rng, start)


def transition(start, end, duration_s: float) -> np.ndarray:
    """The hand between trials (n, 2) m: still 50 ms, a minimum-jerk move, still 50 ms."""
    t = movements.sample_times(duration_s)
    s = (t - 0.05) / max(duration_s - 0.1, 1e-3)
    return start + min_jerk(s)[:, None] * (np.asarray(end) - start)


def simulate_behaviour(
    conditions: Conditions, kinds: np.ndarray, rng: np.random.Generator, flags_rng
):
    """The trial plan and timestamps (s), hand, cursor, eye (N, 2) m at ``BEHAVIOUR_HZ``."""
    lead_in = 0.5
    hand_parts = [np.zeros((int(lead_in * BEHAVIOUR_HZ), 2))]
    eye_parts = [np.zeros((int(lead_in * BEHAVIOUR_HZ), 2))]
    n = len(kinds)
    events = {name: np.full(n, np.nan) for name in ("target_on", "go_cue", "begins", "ends")}
    start, stop = np.zeros(n), np.zeros(n)
    condition = np.full(n, -1)
    targets, end_position = [], np.zeros((n, 2))
    clock = len(hand_parts[0])  # samples, so trial times are exact multiples of 1 ms
    position = np.zeros(2)
    for k, kind in enumerate(kinds):
        part = segment(rng, MOVEMENT_KINDS[kind], conditions, position)
        if k > 0:
            distance = float(np.linalg.norm(part.hand[0] - position))
            gap = max(rng.uniform(*GAP_S), 0.1 + 1.875 * distance / TRANSITION_PEAK_M_S)
            moving = transition(position, part.hand[0], gap)
            hand_parts.append(moving)
            eye_parts.append(movements.ahead(moving, movements.EYE_LEAD_S))
            clock += len(moving)
        start[k] = clock / BEHAVIOUR_HZ
        for name, value in (
            ("target_on", part.target_on),
            ("go_cue", part.go_cue),
            ("begins", part.move_begins),
            ("ends", part.move_ends),
        ):
            events[name][k] = start[k] + value
        hand_parts.append(part.hand)
        eye_parts.append(part.eye)
        clock += len(part.hand)
        stop[k] = clock / BEHAVIOUR_HZ
        condition[k] = part.condition
        targets.append(part.targets)
        position = part.hand[-1]
        end_position[k] = position
    tail = np.repeat(position[None, :], int(0.5 * BEHAVIOUR_HZ), axis=0)
    hand = np.concatenate([*hand_parts, tail])
    eye = np.concatenate([*eye_parts, tail])
    timestamps = np.arange(len(hand)) / BEHAVIOUR_HZ
    hand += 3e-5 * rng.standard_normal(hand.shape)
    eye += 2e-3 * rng.standard_normal(eye.shape)
    latency = int(round(0.01 * BEHAVIOUR_HZ))
    cursor = np.concatenate([np.repeat(hand[:1], latency, axis=0), hand[:-latency]])
    flags = flags_rng.random(n)
    maze = kinds == MOVEMENT_KINDS.index("centre_out")
    plan = TrialPlan(
        kind=kinds,
        condition=condition,
        start=start,
        target_on=events["target_on"],
        go_cue=events["go_cue"],
        move_begins=events["begins"],
        move_ends=events["ends"],
        stop=stop,
        discard=((flags < 0.04) & maze).astype(np.uint8),
        success=((flags > 0.96) & maze).astype(np.uint8) ^ 1,
        targets=targets,
        end_position=end_position,
    )
    return plan, timestamps, hand, cursor, eye
