"""A Jenkins-like synthetic session: behaviour and spiking, simulated in numpy.

The model (all times in s, positions in m, velocities in m/s):

* **Behaviour** (:mod:`jenkins_env.data.behaviour`). Trials of six kinds (``MOVEMENT_KINDS``,
  paths in :mod:`jenkins_env.data.movements`): the centre-out maze block of DANDI 000070 and
  continuous movement (random-target pursuit, circles, figure-eights, off-centre holds, slow
  drifts). They are interleaved in cycles of ``CYCLE_TRIALS`` trials, each cycle a random
  order of 5 centre-out, 2 pursuit, 1 circle or figure-eight (alternating by cycle), 1 hold
  and 1 drift, so every stretch of 10 % of a session holds every kind. Centre-out trials
  start at the centre; the others start where the hand is. Between trials (0.35-0.55 s,
  longer for long transitions; not part of any trial) the hand moves to the next start.
* **Spiking.** Each unit's rate is ``scale * exp(w . x(t))`` where ``x(t)`` holds hand
  velocity (compressed above ``SATURATION_SPEED_M_S``), speed and position ``LEAD_S`` in the
  future (units lead the hand, for any movement), three shared latent fluctuations unrelated to movement (smoothed noise of
  0.1, 0.3 and 1 s), and, in centre-out trials only, preparatory activity tuned to the target
  that builds after target onset and a rotating 2-D state (about 1.5 Hz) during the reach.
  ``scale`` sets each unit's mean rate in the movement epoch of centre-out trials (-250 to
  +450 ms around movement onset) to a draw from the real distribution of that epoch
  (``MOVE_EPOCH_RATE_QUANTILES_HZ``). Spikes are Poisson given the rate times a gamma gain
  held for 100 ms, so counts are over-dispersed (Fano about 1.2 in 100 ms windows), less so
  while the hand moves.
* **Flags.** About 4 % of centre-out trials are discarded (``discard_trial``) and 4 % failed
  (``task_success == 0``), as in real sessions; continuous trials are all valid.

Everything is drawn from ``numpy.random.Generator`` streams spawned from ``SynthConfig.seed``
(one per part: conditions, schedule, behaviour, units, spikes, shared latents), so a config
gives the same arrays with the same numpy, and the units of a seed do not depend on the trial
count. The default session (1000 trials, 192 units: 3,900 s, 166,000 bins in trials) simulates
in about 6 s and writes in about 10 s (690 MB peak); reading it back takes about 5 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jenkins_env.data import movements
from jenkins_env.data.behaviour import TrialPlan, schedule, simulate_behaviour
from jenkins_env.data.movements import BEHAVIOUR_HZ, Conditions

GENERATOR_VERSION = 4
"""Bumped whenever the model changes what a seed produces (names the cached default file)."""

GRID_S = 0.01
"""Resolution of the simulated rates (s); spike times are uniform within a grid cell."""

LEAD_S = 0.09
"""Neural activity leads hand kinematics by this much (s)."""

MOVE_EPOCH_S = (-0.25, 0.45)
"""The movement epoch around movement onset (s) whose unit rates are anchored to real data."""

MOVE_EPOCH_RATE_QUANTILES_HZ = {0.10: 0.48, 0.25: 1.37, 0.50: 3.13, 0.75: 6.10, 0.90: 9.46}
"""Unit-rate percentiles of Jenkins in the movement epoch (NLB MC_Maze_Small, 142 units)."""

MIN_RATE_HZ = 0.05

GAIN_BLOCK_S = 0.1
"""Duration over which one gamma gain multiplies a unit's rate (s)."""

FANO_EXCESS_REST = 0.2
FANO_EXCESS_MOVING = 0.01
"""Fano factor minus one of a 100 ms count (private part) outside and during movement."""

MOVING_SPEED_M_S = 0.05
"""A gain block counts as movement when the led hand speed exceeds this (m/s)."""

MIN_GAIN_SHAPE = 0.5
"""Smallest gamma shape, so near-silent blocks do not get extreme gains."""

SHARED_WIDTHS_S = (0.1, 0.3, 1.0)
"""Smoothing widths (s, Gaussian sigma) of the shared latent fluctuations."""

VELOCITY_SCALE_M_S = 0.7
POSITION_SCALE_M = 0.1
"""Velocity and position are divided by these before the units' weights."""

VELOCITY_TUNING = (2.5, 0.75)
"""Mean and spread of a unit's velocity weight (on velocity / ``VELOCITY_SCALE_M_S``), before
the M1 / PMd factor. Set so that the project's ridge decodes the centre-out block's held-out
trials at about, and not above, a Wiener filter's R² on real Jenkins maze reaches (0.74
against 0.75); generator v3's 2.0 gave 0.71, harder than the real data."""

SATURATION_SPEED_M_S = 0.8
"""Speeds well above this drive the units less than linearly (tanh), as rates saturate."""

N_DRIVE = 14
"""Columns of ``x(t)``: velocity (2), speed, prep (4), rotation (2), position (2), shared (3)."""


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


def grid_centres(timestamps: np.ndarray) -> np.ndarray:
    return (np.arange(int(np.floor(timestamps[-1] / GRID_S))) + 0.5) * GRID_S


def cells(t0: float, t1: float) -> slice:
    return slice(int(t0 / GRID_S), int(np.ceil(t1 / GRID_S)))


def noise_kernel(width_s: float) -> np.ndarray:
    """The Gaussian of sigma ``width_s`` (out to 3 sigma, on the grid) that keeps unit variance."""
    sigma = width_s / GRID_S
    offsets = np.arange(-int(3 * sigma), int(3 * sigma) + 1)
    kernel = np.exp(-0.5 * (offsets / sigma) ** 2)
    kernel /= np.sqrt((kernel**2).sum())
    return kernel


def smoothed_noise(rng: np.random.Generator, n: int, width_s: float) -> np.ndarray:
    """Unit-variance Gaussian noise smoothed by a Gaussian of sigma ``width_s`` (n cells)."""
    kernel = noise_kernel(width_s)
    return np.convolve(rng.standard_normal(n + len(kernel) - 1), kernel, mode="valid")


def kinematic_drive(velocity: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The drive's movement columns (n, 5) for led hand velocity (n, 2) m/s and position (n, 2) m:
    velocity compressed above ``SATURATION_SPEED_M_S`` and scaled, its speed, scaled position."""
    speed = np.linalg.norm(velocity, axis=1, keepdims=True)
    v = velocity * (
        SATURATION_SPEED_M_S * np.tanh(speed / SATURATION_SPEED_M_S) / np.maximum(speed, 1e-9)
    )
    v /= VELOCITY_SCALE_M_S
    return np.concatenate(
        [v, np.linalg.norm(v, axis=1, keepdims=True), position / POSITION_SCALE_M], 1
    )


KINEMATIC_COLUMNS = [0, 1, 2, 9, 10]
"""Columns of ``x(t)`` that :func:`kinematic_drive` fills."""
SHARED_COLUMNS = [11, 12, 13]
"""Columns of ``x(t)`` holding the shared fluctuations, one per ``SHARED_WIDTHS_S``."""


def latent_state(conditions, trials: TrialPlan, timestamps, hand, rng) -> np.ndarray:
    """The drive ``x(t)`` (n_grid, ``N_DRIVE``) on the ``GRID_S`` grid (see the module doc)."""
    centre = grid_centres(timestamps)
    n_grid = len(centre)
    velocity = np.gradient(hand, timestamps, axis=0)
    ahead = np.minimum(np.round((centre + LEAD_S) * BEHAVIOUR_HZ).astype(int), len(hand) - 1)
    # Average over the 10 ms cell so the rate sees no tracking noise.
    kernel = np.ones(int(GRID_S * BEHAVIOUR_HZ)) / (GRID_S * BEHAVIOUR_HZ)

    def smooth(series):
        return np.stack([np.convolve(series[:, d], kernel, mode="same") for d in range(2)], 1)

    x = np.zeros((n_grid, N_DRIVE))
    x[:, KINEMATIC_COLUMNS] = kinematic_drive(smooth(velocity)[ahead], smooth(hand)[ahead])
    for column, width in zip(SHARED_COLUMNS, SHARED_WIDTHS_S, strict=True):
        x[:, column] = smoothed_noise(rng, n_grid, width)
    omega = 2 * np.pi * 1.5
    for k in np.flatnonzero(trials.condition >= 0):
        c = trials.condition[k]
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
    """Each unit's loading (``N_DRIVE``, n_units) on the drive; M1 (area 1) leans on velocity."""
    m1 = area == 1
    preferred = rng.uniform(0, 2 * np.pi, n_units)
    velocity_gain = np.abs(rng.normal(*VELOCITY_TUNING, n_units)) * np.where(m1, 1.1, 0.8)
    prep_angle = preferred + rng.normal(0.0, 0.6, n_units)
    prep_gain = rng.uniform(0.3, 0.8, n_units) * np.where(m1, 0.8, 1.3)
    w = np.empty((N_DRIVE, n_units))
    w[0] = velocity_gain * np.cos(preferred)
    w[1] = velocity_gain * np.sin(preferred)
    w[2] = rng.normal(0.3, 0.4, n_units)
    w[3] = prep_gain * np.cos(prep_angle)
    w[4] = prep_gain * np.sin(prep_angle)
    w[5] = rng.normal(0.0, 0.3, n_units)
    w[6] = rng.normal(0.2, 0.3, n_units)
    w[7:9] = rng.normal(0.0, 0.5, (2, n_units))
    w[9:11] = rng.normal(0.0, 0.15, (2, n_units))
    w[11:14] = rng.normal(0.0, 0.08, (3, n_units))
    return w


def move_epoch_rates(rng: np.random.Generator, n_units: int) -> np.ndarray:
    """Unit rates (Hz) in the movement epoch at the real quantiles (log-linear in z).

    Units take evenly spaced quantiles in a random order, so even a small population has the
    real percentiles.
    """
    from statistics import NormalDist

    probs = np.array(sorted(MOVE_EPOCH_RATE_QUANTILES_HZ))
    z_knots = np.array([NormalDist().inv_cdf(p) for p in probs])
    log_knots = np.log([MOVE_EPOCH_RATE_QUANTILES_HZ[p] for p in probs])
    levels = (rng.permutation(n_units) + 0.5) / n_units
    z = np.array([NormalDist().inv_cdf(p) for p in levels])
    log_rate = np.interp(z, z_knots, log_knots)
    # Beyond the outer percentiles, continue the outer segments' slopes.
    low_slope = (log_knots[1] - log_knots[0]) / (z_knots[1] - z_knots[0])
    high_slope = (log_knots[-1] - log_knots[-2]) / (z_knots[-1] - z_knots[-2])
    log_rate = np.where(z < z_knots[0], log_knots[0] + low_slope * (z - z_knots[0]), log_rate)
    log_rate = np.where(z > z_knots[-1], log_knots[-1] + high_slope * (z - z_knots[-1]), log_rate)
    return np.maximum(np.exp(log_rate), MIN_RATE_HZ)


def move_epoch_cells(trials: TrialPlan, n_grid: int) -> np.ndarray:
    """Grid cells inside the movement epoch of a centre-out trial (all cells if none)."""
    inside = np.zeros(n_grid, dtype=bool)
    for onset in trials.move_begins[np.isfinite(trials.move_begins)]:
        inside[cells(onset + MOVE_EPOCH_S[0], onset + MOVE_EPOCH_S[1])] = True
    return inside if inside.any() else np.ones(n_grid, dtype=bool)


def movement_blocks(x: np.ndarray, n_blocks: int) -> np.ndarray:
    """Gain blocks during which the led hand speed exceeds ``MOVING_SPEED_M_S``."""
    per_block = int(round(GAIN_BLOCK_S / GRID_S))
    speed = np.zeros(n_blocks * per_block)
    speed[: len(x)] = x[:, 2] * VELOCITY_SCALE_M_S
    return speed.reshape(n_blocks, per_block).max(axis=1) > MOVING_SPEED_M_S


def rate_scale(x, weights, epoch_rates, epoch_cells, chunk: int = 20000) -> np.ndarray:
    """Each unit's ``scale`` (U,): its mean rate over ``epoch_cells`` is then ``epoch_rates`` (Hz)."""
    reference = np.zeros(weights.shape[1])
    for a in range(0, len(x), chunk):
        inside = epoch_cells[a : a + chunk]
        reference += np.exp(x[a : a + chunk][inside] @ weights).sum(axis=0)
    return epoch_rates * epoch_cells.sum() / reference


def fano_excess(moving: np.ndarray) -> np.ndarray:
    """The private count variability (Fano factor - 1) of gain blocks that move or rest."""
    return np.where(moving, FANO_EXCESS_MOVING, FANO_EXCESS_REST)


def block_gains(rng: np.random.Generator, expected: np.ndarray, excess) -> np.ndarray:
    """Gamma gains of mean 1 for blocks of ``expected`` counts, so a block's count has Fano
    ``1 + excess`` (the shape floored at ``MIN_GAIN_SHAPE`` for near-silent blocks)."""
    shape = np.clip(expected / excess, MIN_GAIN_SHAPE, None)
    return rng.gamma(shape, 1.0 / shape)


def simulate_spikes(
    rng: np.random.Generator,
    x: np.ndarray,
    weights: np.ndarray,
    epoch_rates: np.ndarray,
    epoch_cells: np.ndarray,
    chunk: int = 20000,
    progress=None,
):
    """Sorted spike times per unit: (flat times, cumulative end index per unit)."""
    n_grid, n_units = len(x), weights.shape[1]
    scale = rate_scale(x, weights, epoch_rates, epoch_cells, chunk)
    cells_per_block = int(round(GAIN_BLOCK_S / GRID_S))
    n_blocks = -(-n_grid // cells_per_block)
    excess = fano_excess(movement_blocks(x, n_blocks))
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
        gain = block_gains(rng, expected, excess[a // cells_per_block :][:blocks, None])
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


@dataclass(frozen=True)
class _Drive:
    """Everything a session's spikes are drawn from (see :func:`simulate`)."""

    conditions: Conditions
    behaviour: tuple
    """``simulate_behaviour``'s (trials, timestamps, hand, cursor, eye)."""
    area: np.ndarray
    epoch_rates: np.ndarray
    weights: np.ndarray
    x: np.ndarray
    spike_rng: np.random.Generator


def _simulate_drive(config: SynthConfig) -> _Drive:
    # One independent stream per part, so e.g. the units do not change with the trial count.
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(6)]
    conditions = movements.make_conditions(streams[0])
    kinds = schedule(streams[1], config.n_trials)
    behaviour = simulate_behaviour(conditions, kinds, streams[2], streams[1])
    trials, timestamps, hand = behaviour[:3]
    area = (np.arange(config.n_units) >= config.n_units // 2).astype(int)
    units_rng = streams[3]
    epoch_rates = move_epoch_rates(units_rng, config.n_units)
    weights = unit_weights(units_rng, config.n_units, area)
    x = latent_state(conditions, trials, timestamps, hand, streams[5])
    return _Drive(conditions, behaviour, area, epoch_rates, weights, x, streams[4])


@dataclass(frozen=True)
class SpikingModel:
    """How a session turns its drive ``x`` (n, ``N_DRIVE``) into rates: ``scale * exp(x @ weights)`` Hz."""

    weights: np.ndarray
    """(``N_DRIVE``, n_units) loadings."""
    scale: np.ndarray
    """(n_units,) rate scales."""


def spiking_model(config: SynthConfig) -> SpikingModel:
    """The units of the session ``config`` simulates (simulates its behaviour, not its spikes)."""
    d = _simulate_drive(config)
    cells = move_epoch_cells(d.behaviour[0], len(d.x))
    return SpikingModel(d.weights, rate_scale(d.x, d.weights, d.epoch_rates, cells))


def simulate(config: SynthConfig, progress=None) -> Synthetic:
    """Run the whole model for ``config``; ``progress`` is an optional tqdm over grid cells."""
    d = _simulate_drive(config)
    trials, timestamps, hand, cursor, eye = d.behaviour
    x = d.x
    if progress is not None:
        progress.total = len(x)
        progress.set_description("simulating spikes")
    spike_times, spike_index = simulate_spikes(
        d.spike_rng,
        x,
        d.weights,
        d.epoch_rates,
        move_epoch_cells(trials, len(x)),
        progress=progress,
    )
    return Synthetic(
        config=config,
        conditions=d.conditions,
        trials=trials,
        timestamps=timestamps,
        hand=hand,
        cursor=cursor,
        eye=eye,
        spike_times=spike_times,
        spike_index=spike_index,
        mean_rates_hz=np.diff(spike_index, prepend=0) / float(timestamps[-1]),
        unit_area=d.area,
    )
