"""The ground-truth encoder: the embedded default session's own spiking model, one bin a step.

The default session (:mod:`jenkins_env.data.synth`) draws each unit's spikes from the rate
``scale * exp(w . x(t))``, whose drive ``x`` holds the hand's velocity, speed and position
``LEAD_S`` ahead and three shared fluctuations, with a gamma gain per 100 ms block. The
learned encoders imitate the recorded spikes; this one *is* their source, so it answers
whether a decoder's score on a movement is set by the encoder or by the neurons: decode its
spikes (``jenkins demo --encoder generator``) and compare. It exists for the embedded
session only (there is no such model of a real recording).

Differences from the session's simulation, all small:

* no preparatory or rotational terms: those need a maze condition, and the session's
  continuous trials have none either;
* the hand's position is the planned velocity integrated from the centre at ``reset`` and
  kept inside the session's workspace (``WORKSPACE_HALF_M``), and the led velocity is the plan's (constant within each 20 ms bin, so no 10 ms smoothing);
* a block's gamma gain is drawn after the block before it, from the rates planned then; a
  stream's first block has gain 1 and its first bin no shared fluctuation;
* counts above 8 count as 8, the count-class ceiling every encoder shares.
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from jenkins_env.constants import BIN_S, LOOKAHEAD_BINS
from jenkins_env.data import synth
from jenkins_env.data.movements import WORKSPACE_HALF_M
from jenkins_env.encoders.analytic import CountClassProbs, sample_class_major
from jenkins_env.encoders.base import Encoder

KIND = "encoder/generator"
CELLS_PER_BIN = round(BIN_S / synth.GRID_S)
BLOCK_BINS = round(synth.GAIN_BLOCK_S / BIN_S)
LEAD_TIMES_S = (np.arange(CELLS_PER_BIN) + 0.5) * synth.GRID_S + synth.LEAD_S
"""When, after its bin starts, each grid cell of a bin reads the hand (s)."""


class GeneratorEncoder(Encoder):
    """Counts drawn from a :class:`~jenkins_env.data.synth.SpikingModel` (see the module doc)."""

    def __init__(self, model: synth.SpikingModel, card: dict):
        super().__init__(model.weights.shape[1], card)
        self.model = model
        self._kernels = [synth.noise_kernel(width) for width in synth.SHARED_WIDTHS_S]
        self._poisson = CountClassProbs(np.zeros(self.n_units))
        self._reset_all(0)

    @classmethod
    def default_session(cls) -> GeneratorEncoder:
        """The model of the embedded default session (its units; ~7 s the first time)."""
        model, card = _default_session_model()
        return cls(model, copy.deepcopy(card))  # each encoder its own card; the model is read-only

    def _reset_all(self, n_streams: int) -> None:
        self._position = np.zeros((n_streams, 2))
        self._bin = np.zeros(n_streams, dtype=np.int64)
        self._gain = np.ones((n_streams, self.n_units))
        self._noise = [np.zeros((n_streams, len(k) + CELLS_PER_BIN - 1)) for k in self._kernels]
        self._noise_ready = np.zeros(n_streams, dtype=bool)
        self._next_expected = np.zeros((n_streams, self.n_units))
        self._next_moving = np.zeros(n_streams, dtype=bool)

    def _reset_some(self, indices: np.ndarray) -> None:
        self._position[indices] = 0.0
        self._bin[indices] = 0
        self._gain[indices] = 1.0
        for noise in self._noise:
            noise[indices] = 0.0
        self._noise_ready[indices] = False

    def _shared(self) -> np.ndarray:
        """The shared fluctuations (n_streams, cells, 3) of this bin's grid cells."""
        out = np.empty((len(self._bin), CELLS_PER_BIN, len(self._kernels)))
        for i, (noise, kernel) in enumerate(zip(self._noise, self._kernels, strict=True)):
            for cell in range(CELLS_PER_BIN):
                out[:, cell, i] = noise[:, cell : cell + len(kernel)] @ kernel
        return out

    def _cell_rates(self, lookahead, position, shared, first_bin: int, n_bins: int):
        """Rates (streams, n_bins * cells, U) Hz of look-ahead bins ``first_bin`` on, for hands
        at ``position`` (streams, 2) m when the look-ahead starts and shared fluctuations
        ``shared`` (streams, 1 or cells, 3); and each cell's led speed (m/s, compressed as the
        drive sees it)."""
        ahead_s = (first_bin + np.arange(n_bins))[:, None] * BIN_S + LEAD_TIMES_S
        ahead_s = ahead_s.ravel()
        rows = np.minimum((ahead_s // BIN_S).astype(int), LOOKAHEAD_BINS - 1)
        travelled = np.cumsum(lookahead, axis=1) * BIN_S - lookahead * BIN_S  # to each row's start
        velocity = lookahead[:, rows]
        position = (
            position[:, None]
            + travelled[:, rows]
            + (ahead_s - rows * BIN_S)[None, :, None] * velocity
        )
        n_streams, n_cells = len(lookahead), len(rows)
        kinematic = synth.kinematic_drive(velocity.reshape(-1, 2), position.reshape(-1, 2))
        x = np.zeros((n_streams * n_cells, synth.N_DRIVE))
        x[:, synth.KINEMATIC_COLUMNS] = kinematic
        shared = np.broadcast_to(shared, (n_streams, n_cells, len(self._kernels)))
        x[:, synth.SHARED_COLUMNS] = shared.reshape(-1, len(self._kernels))
        rates = np.exp(x @ self.model.weights) * self.model.scale
        speed = kinematic[:, 2].reshape(n_streams, n_cells) * synth.VELOCITY_SCALE_M_S
        return rates.reshape(n_streams, n_cells, -1), speed

    def _class_probs(self, prev_counts, lookahead) -> np.ndarray:
        lookahead = lookahead.astype(np.float64)
        shared = self._shared()
        rates, _ = self._cell_rates(lookahead, self._position, shared, 0, 1)
        mean = self._gain * rates.sum(axis=1) * synth.GRID_S
        # The next block's gain is drawn from what is planned for it now (see the module doc).
        starting = (self._bin + 1) % BLOCK_BINS == 0
        if starting.any():
            held = shared[starting, -1:]
            block, speed = self._cell_rates(
                lookahead[starting], self._position[starting], held, 1, BLOCK_BINS
            )
            self._next_expected[starting] = block.sum(axis=1) * synth.GRID_S
            self._next_moving[starting] = speed.max(axis=1) > synth.MOVING_SPEED_M_S
        # Trials replayed end to end (``jenkins eval encoder``) skip the moves between them, so
        # the integrated hand could drift off; it stays where the session's hand can be.
        np.clip(
            self._position + lookahead[:, 0] * BIN_S,
            -WORKSPACE_HALF_M,
            WORKSPACE_HALF_M,
            out=self._position,
        )
        return self._poisson(mean).reshape(len(mean), self.n_units, -1)

    def _sample(self, probs, rngs) -> np.ndarray:
        counts = sample_class_major(probs, rngs)
        for noise in self._noise:  # one bin on: every stream's noise moves by its cells
            noise[:, :-CELLS_PER_BIN] = noise[:, CELLS_PER_BIN:]
        self._bin += 1
        starting = self._bin % BLOCK_BINS == 0
        for i, rng in enumerate(rngs):  # each stream draws from its own generator
            for noise in self._noise:
                if self._noise_ready[i]:
                    noise[i, -CELLS_PER_BIN:] = rng.standard_normal(CELLS_PER_BIN)
                else:
                    noise[i] = rng.standard_normal(noise.shape[1])
            if starting[i]:
                excess = synth.fano_excess(self._next_moving[i])
                self._gain[i] = synth.block_gains(rng, self._next_expected[i], excess)
        self._noise_ready[:] = True
        return counts


@functools.cache
def _default_session_model() -> tuple[synth.SpikingModel, dict]:
    from jenkins_env.data import read_session
    from jenkins_env.data.synth_nwb import (
        DEFAULT_SEED,
        DEFAULT_TRIALS,
        DEFAULT_UNITS,
        default_session_path,
    )
    from jenkins_env.train.encoder import data_card

    config = synth.SynthConfig(n_trials=DEFAULT_TRIALS, n_units=DEFAULT_UNITS, seed=DEFAULT_SEED)
    path = default_session_path()
    card = {
        "kind": KIND,
        "n_units": DEFAULT_UNITS,
        "bin_s": BIN_S,
        "lookahead_bins": LOOKAHEAD_BINS,
        "generator_version": synth.GENERATOR_VERSION,
        "data": data_card(read_session(path), path),
    }
    return synth.spiking_model(config), card
