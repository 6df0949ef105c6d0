"""A Jenkins-like synthetic reaching session: behaviour and spiking, simulated in numpy.

The model (all times in s, positions in m, velocities in m/s):

* **Task.** Delayed reaches from a centre hold to one of 40 conditions: centre-out straight
  reaches to 8 directions (0, 45, ..., 315 degrees), curved reaches (a barrier forces a bow
  to either side) and via-point reaches (two overlapping sub-movements). Each condition has a
  fixed target 10-15 cm away. A trial is a hold (0.3-0.5 s), target onset, a delay
  (0.3-0.9 s), the go cue, a reaction time (log-normal, median 0.32 s), a minimum-jerk reach
  (bell-shaped speed, peak 0.5-1 m/s), a hold at the target, then the hand returns to the
  centre during the inter-trial gap.
* **Spiking.** Each unit's rate is ``mean_rate * exp(w . x(t)) / <exp(w . x)>`` where ``x(t)``
  holds hand velocity and speed 100 ms in the future (units lead the hand), preparatory
  activity tuned to the target that builds after target onset, and a rotating 2-D state
  (about 1.5 Hz) during the movement. Mean rates are log-normal (median 1.5 Hz, sigma 1.2:
  mean about 3 Hz, a third to 40 % of units under 1 Hz). Spikes are Poisson given the rate times a
  gamma gain held for 100 ms, so counts are over-dispersed (Fano about 1.2 in 100 ms
  windows), less so during the movement.
* **Flags.** About 4 % of trials are discarded (``discard_trial``) and 4 % failed
  (``task_success == 0``), as in real sessions.

Everything is drawn from ``numpy.random.Generator`` streams spawned from ``SynthConfig.seed``
(one per part: conditions, trials, behaviour, units, spikes), so a config gives the same
arrays with the same numpy, and the units of a seed do not depend on the trial count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GENERATOR_VERSION = 2
"""Bumped whenever the model changes what a seed produces (names the cached default file)."""

BEHAVIOUR_HZ = 1000.0
"""Sampling rate of the hand, cursor and eye series (Hz)."""

GRID_S = 0.01
"""Resolution of the simulated rates (s); spike times are uniform within a grid cell."""

LEAD_S = 0.1
"""Neural activity leads hand velocity by this much (s)."""

GAIN_BLOCK_S = 0.1
"""Duration over which one gamma gain multiplies a unit's rate (s)."""

FANO_EXCESS_REST = 0.35
FANO_EXCESS_MOVING = 0.01
"""Fano factor minus one of a 100 ms count outside and during movement."""

MIN_GAIN_SHAPE = 0.5
"""Smallest gamma shape, so near-silent blocks do not get extreme gains."""

SPEED_JITTER = 0.02
N_DIRECTIONS = 8
KINDS = ("straight", "curved", "via_point")
N_CONDITIONS = N_DIRECTIONS * (1 + 2 + 2)


@dataclass(frozen=True)
class SynthConfig:
    """What to simulate: ``n_trials`` trials of ``n_units`` units from ``seed``."""

    n_trials: int = 1000
    n_units: int = 192
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_trials", "n_units"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")


@dataclass(frozen=True)
class Conditions:
    """The 40 reach conditions: kind (index into ``KINDS``), side (-1, 0, +1), target (m)."""

    kind: np.ndarray
    side: np.ndarray
    angle: np.ndarray
    target: np.ndarray
    via: np.ndarray
    peak_speed: np.ndarray


@dataclass(frozen=True)
class TrialPlan:
    """Per-trial times (s, session clock), condition and flags."""

    condition: np.ndarray
    start: np.ndarray
    target_on: np.ndarray
    go_cue: np.ndarray
    move_begins: np.ndarray
    move_ends: np.ndarray
    stop: np.ndarray
    return_ends: np.ndarray
    discard: np.ndarray
    success: np.ndarray


@dataclass(frozen=True)
class Synthetic:
    """A simulated session: conditions, trials, behaviour samples and sorted spike times."""

    config: SynthConfig
    conditions: Conditions
    trials: TrialPlan
    timestamps: np.ndarray
    hand: np.ndarray
    cursor: np.ndarray
    eye: np.ndarray
    spike_times: np.ndarray
    spike_index: np.ndarray
    mean_rates_hz: np.ndarray
    unit_area: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.timestamps[-1])


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress 0 -> 1 for normalised time ``s`` (clipped to [0, 1])."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def make_conditions(rng: np.random.Generator) -> Conditions:
    kinds, sides, angles = [], [], []
    for kind, kind_sides in ((0, (0,)), (1, (-1, 1)), (2, (-1, 1))):
        for direction in range(N_DIRECTIONS):
            for side in kind_sides:
                kinds.append(kind)
                sides.append(side)
                angles.append(direction * 2 * np.pi / N_DIRECTIONS)
    angle = np.array(angles)
    n = len(angle)
    distance = rng.uniform(0.10, 0.15, n)
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    perp = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
    side = np.array(sides, dtype=float)
    target = unit * distance[:, None]
    via = target * 0.55 + perp * (side * 0.35 * distance)[:, None]
    return Conditions(
        kind=np.array(kinds),
        side=np.array(sides),
        angle=angle,
        target=target,
        via=via,
        peak_speed=rng.uniform(0.6, 0.9, n),
    )


def plan_trials(rng: np.random.Generator, n_trials: int, conditions: Conditions) -> TrialPlan:
    n_cond = len(conditions.kind)
    condition = rng.integers(0, n_cond, n_trials)
    hold = rng.uniform(0.3, 0.5, n_trials)
    delay = rng.uniform(0.3, 0.9, n_trials)
    reaction = np.clip(rng.lognormal(np.log(0.32), 0.18, n_trials), 0.2, 0.6)
    distance = np.linalg.norm(conditions.target[condition], axis=1)
    peak = conditions.peak_speed[condition] * np.clip(
        1 + SPEED_JITTER * rng.standard_normal(n_trials), 0.8, 1.2
    )
    path_factor = np.where(conditions.kind[condition] == 0, 1.0, 1.3)
    duration = 1.875 * distance * path_factor / peak
    after = rng.uniform(0.3, 0.45, n_trials)
    gap = rng.uniform(0.35, 0.55, n_trials)
    length = hold + delay + reaction + duration + after
    start = 0.5 + np.concatenate([[0.0], np.cumsum(length + gap)[:-1]])
    target_on = start + hold
    go_cue = target_on + delay
    move_begins = go_cue + reaction
    move_ends = move_begins + duration
    stop = move_ends + after
    flags = rng.random(n_trials)
    return TrialPlan(
        condition=condition,
        start=start,
        target_on=target_on,
        go_cue=go_cue,
        move_begins=move_begins,
        move_ends=move_ends,
        stop=stop,
        return_ends=stop + gap - 0.05,
        discard=(flags < 0.04).astype(np.uint8),
        success=(flags > 0.96).astype(np.uint8) ^ 1,
    )


def reach_path(conditions: Conditions, c: int, s: np.ndarray) -> np.ndarray:
    """Hand position (len(s), 2) m along condition ``c`` at normalised reach time ``s``."""
    target = conditions.target[c]
    kind = conditions.kind[c]
    if kind == 0:
        return min_jerk(s)[:, None] * target
    if kind == 1:
        distance = np.linalg.norm(target)
        perp = np.array([-target[1], target[0]]) / distance
        progress = min_jerk(s)
        bow = 4.0 * progress * (1.0 - progress) * 0.25 * distance * conditions.side[c]
        return progress[:, None] * target + bow[:, None] * perp
    via = conditions.via[c]
    first = min_jerk(s / 0.55)
    second = min_jerk((s - 0.45) / 0.55)
    return first[:, None] * via + second[:, None] * (target - via)


def simulate_behaviour(conditions: Conditions, trials: TrialPlan, rng: np.random.Generator):
    """Timestamps (s) and hand, cursor, eye positions (N, 2) m at ``BEHAVIOUR_HZ``."""
    dt = 1.0 / BEHAVIOUR_HZ
    duration = trials.return_ends[-1] + 0.5
    timestamps = np.arange(int(np.ceil(duration * BEHAVIOUR_HZ))) * dt
    hand = np.zeros((len(timestamps), 2))
    eye = np.zeros((len(timestamps), 2))

    def index(t):
        return np.searchsorted(timestamps, t)

    for k, c in enumerate(trials.condition):
        target = conditions.target[c]
        a, b = index(trials.move_begins[k]), index(trials.move_ends[k])
        s = (timestamps[a:b] - trials.move_begins[k]) / (
            trials.move_ends[k] - trials.move_begins[k]
        )
        hand[a:b] = reach_path(conditions, c, s)
        r0, r1 = index(trials.stop[k] + 0.05), index(trials.return_ends[k])
        hand[b:r0] = target
        back = (timestamps[r0:r1] - timestamps[r0]) / max(timestamps[r1 - 1] - timestamps[r0], dt)
        hand[r0:r1] = (1.0 - min_jerk(back))[:, None] * target
        eye[index(trials.target_on[k] + 0.18) : r0] = target
    hand += 3e-5 * rng.standard_normal(hand.shape)
    eye += 2e-3 * rng.standard_normal(eye.shape)
    latency = int(round(0.01 * BEHAVIOUR_HZ))
    cursor = np.concatenate([np.repeat(hand[:1], latency, axis=0), hand[:-latency]])
    return timestamps, hand, cursor, eye


def latent_state(conditions: Conditions, trials: TrialPlan, timestamps, hand) -> np.ndarray:
    """The drive ``x(t)`` (n_grid, 9) on the ``GRID_S`` grid: velocity, speed, prep, rotation."""
    n_grid = int(np.floor(timestamps[-1] / GRID_S))
    centre = (np.arange(n_grid) + 0.5) * GRID_S
    velocity = np.gradient(hand, timestamps, axis=0)
    ahead = np.minimum(np.round((centre + LEAD_S) * BEHAVIOUR_HZ).astype(int), len(hand) - 1)
    # Average the velocity over the 10 ms cell so the rate sees no tracking noise.
    kernel = np.ones(int(GRID_S * BEHAVIOUR_HZ)) / (GRID_S * BEHAVIOUR_HZ)
    smooth = np.stack([np.convolve(velocity[:, d], kernel, mode="same") for d in range(2)], axis=1)
    v = smooth[ahead] / 0.5
    x = np.zeros((n_grid, 9))
    x[:, 0:2] = v
    x[:, 2] = np.linalg.norm(v, axis=1)

    def cells(t0, t1):
        return slice(int(t0 / GRID_S), int(np.ceil(t1 / GRID_S)))

    omega = 2 * np.pi * 1.5
    for k, c in enumerate(trials.condition):
        direction = np.array([np.cos(conditions.angle[c]), np.sin(conditions.angle[c])])
        side = conditions.side[c]
        window = cells(trials.target_on[k], trials.move_ends[k] + 0.3)
        t = centre[window]
        build = 1.0 - np.exp(-np.clip(t - trials.target_on[k] - 0.08, 0.0, None) / 0.15)
        fade = np.exp(-np.clip(t - trials.move_begins[k] - 0.05, 0.0, None) / 0.1)
        prep = build * fade
        x[window, 3:5] = prep[:, None] * direction
        x[window, 5] = prep * side
        x[window, 6] = prep
        t0 = trials.move_begins[k] - 0.1
        t1 = trials.move_ends[k] + 0.15
        window = cells(t0, t1)
        t = centre[window]
        phase = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        envelope = np.sin(np.pi * phase) ** 2
        angle = omega * (t - t0) + conditions.angle[c] + 0.8 * side
        x[window, 7] = envelope * np.cos(angle)
        x[window, 8] = envelope * np.sin(angle)
    return x


def unit_weights(rng: np.random.Generator, n_units: int, area: np.ndarray) -> np.ndarray:
    """Each unit's loading (9, n_units) on the latent drive; M1 (area 1) leans on velocity."""
    m1 = area == 1
    preferred = rng.uniform(0, 2 * np.pi, n_units)
    velocity_gain = np.abs(rng.normal(2.0, 0.6, n_units)) * np.where(m1, 1.1, 0.8)
    prep_angle = preferred + rng.normal(0.0, 0.6, n_units)
    prep_gain = rng.uniform(0.3, 0.8, n_units) * np.where(m1, 0.8, 1.3)
    w = np.empty((9, n_units))
    w[0] = velocity_gain * np.cos(preferred)
    w[1] = velocity_gain * np.sin(preferred)
    w[2] = rng.normal(0.3, 0.4, n_units)
    w[3] = prep_gain * np.cos(prep_angle)
    w[4] = prep_gain * np.sin(prep_angle)
    w[5] = rng.normal(0.0, 0.3, n_units)
    w[6] = rng.normal(0.2, 0.3, n_units)
    w[7:9] = rng.normal(0.0, 0.5, (2, n_units))
    return w


def movement_mask(trials: TrialPlan, n_blocks: int) -> np.ndarray:
    moving = np.zeros(n_blocks, dtype=bool)
    first = np.floor((trials.move_begins - 0.1) / GAIN_BLOCK_S).astype(int)
    last = np.ceil(trials.move_ends / GAIN_BLOCK_S).astype(int)
    for a, b in zip(first, last, strict=True):
        moving[a : min(b, n_blocks)] = True
    return moving


def simulate_spikes(
    rng: np.random.Generator,
    x: np.ndarray,
    weights: np.ndarray,
    mean_rates: np.ndarray,
    trials: TrialPlan,
    chunk: int = 20000,
    progress=None,
):
    """Sorted spike times per unit: (flat times, cumulative end index per unit)."""
    n_grid, n_units = len(x), weights.shape[1]
    norm = np.zeros(n_units)
    for a in range(0, n_grid, chunk):
        norm += np.exp(x[a : a + chunk] @ weights).sum(axis=0)
    scale = mean_rates * n_grid / norm
    cells_per_block = int(round(GAIN_BLOCK_S / GRID_S))
    n_blocks = -(-n_grid // cells_per_block)
    excess = np.where(movement_mask(trials, n_blocks), FANO_EXCESS_MOVING, FANO_EXCESS_REST)
    units_out, times_out = [], []
    chunk -= chunk % cells_per_block
    for a in range(0, n_grid, chunk):
        rate = np.exp(x[a : a + chunk] @ weights) * scale
        # A gamma gain per 100 ms block with variance excess / (expected count): the block's
        # count then has Fano 1 + excess whatever the rate (floored for near-silent blocks).
        blocks = -(-len(rate) // cells_per_block)
        padded = np.zeros((blocks * cells_per_block, n_units))
        padded[: len(rate)] = rate
        expected = padded.reshape(blocks, cells_per_block, n_units).sum(axis=1) * GRID_S
        block_excess = excess[a // cells_per_block :][:blocks, None]
        shape = np.clip(expected / block_excess, MIN_GAIN_SHAPE, None)
        gain = rng.gamma(shape, 1.0 / shape)
        block_gain = np.repeat(gain, cells_per_block, axis=0)
        counts = rng.poisson(rate * block_gain[: len(rate)] * GRID_S)
        cell, unit = np.nonzero(counts)
        n = counts[cell, unit]
        cell, unit = np.repeat(cell, n), np.repeat(unit, n)
        times_out.append((a + cell + rng.random(len(cell))) * GRID_S)
        units_out.append(unit)
        if progress is not None:
            progress.update(len(rate))
    times = np.concatenate(times_out)
    units = np.concatenate(units_out)
    order = np.lexsort((times, units))
    ends = np.cumsum(np.bincount(units, minlength=n_units))
    return times[order], ends


def simulate(config: SynthConfig, progress=None) -> Synthetic:
    """Run the whole model for ``config``; ``progress`` is an optional tqdm over grid cells."""
    # One independent stream per part, so e.g. the units do not change with the trial count.
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(5)]
    conditions = make_conditions(streams[0])
    trials = plan_trials(streams[1], config.n_trials, conditions)
    timestamps, hand, cursor, eye = simulate_behaviour(conditions, trials, streams[2])
    area = (np.arange(config.n_units) >= config.n_units // 2).astype(int)
    units_rng = streams[3]
    mean_rates = units_rng.lognormal(np.log(1.5), 1.2, config.n_units)
    weights = unit_weights(units_rng, config.n_units, area)
    x = latent_state(conditions, trials, timestamps, hand)
    if progress is not None:
        progress.total = len(x)
        progress.set_description("simulating spikes")
    spike_times, spike_index = simulate_spikes(
        streams[4], x, weights, mean_rates, trials, progress=progress
    )
    return Synthetic(
        config=config,
        conditions=conditions,
        trials=trials,
        timestamps=timestamps,
        hand=hand,
        cursor=cursor,
        eye=eye,
        spike_times=spike_times,
        spike_index=spike_index,
        mean_rates_hz=mean_rates,
        unit_area=area,
    )
