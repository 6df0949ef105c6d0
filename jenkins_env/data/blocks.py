"""Recording blocks of a session whose clock restarts, laid end to end.

Some DANDI 000070 sessions were recorded in blocks whose clock starts again near zero, so in
file order their trial times, Hand timestamps and each unit's spike times run back at every
block boundary. A trial starting more than ``CLOCK_RESTART_S`` before the one before it opens a
block; each block's times are moved so that its clock zero comes ``BLOCK_GAP_S`` after the
previous block's last trial ends.
"""

from __future__ import annotations

import numpy as np

CLOCK_RESTART_S = 1.0
"""Time running back by more than this (s) is a restarted clock, not jitter in the order."""

BLOCK_GAP_S = 60.0
"""Gap (s) put between one recording block's last trial and the next block's clock zero."""


class RecordingBlocks:
    """The recording blocks of a session whose clock restarts (one block when it does not).

    ``shift_of_trial`` (n_trials,) s: what each trial's times move by (its block's shift).
    """

    def __init__(self, shifts: np.ndarray, spans: np.ndarray, shift_of_trial: np.ndarray):
        self.shifts, self.spans, self.shift_of_trial = shifts, spans, shift_of_trial
        self.n_blocks = len(shifts)

    @classmethod
    def of_trials(cls, start: np.ndarray, stop: np.ndarray) -> RecordingBlocks:
        """Blocks from the trials' start and stop times (s, file order)."""
        known = np.flatnonzero(np.isfinite(start))
        block = np.zeros(len(start), dtype=np.int64)
        if known.size:
            restarted = np.diff(start[known]) < -CLOCK_RESTART_S
            block[known] = np.concatenate([[0], np.cumsum(restarted)])
            block = np.maximum.accumulate(block)  # a trial without a start stays in its block
        n_blocks = int(block.max()) + 1 if len(block) else 1
        spans = np.zeros((n_blocks, 2))
        for b in range(n_blocks):
            mine = block == b
            spans[b] = np.nanmin(start[mine], initial=np.inf), np.nanmax(stop[mine], initial=0)
        shifts = np.zeros(n_blocks)
        for b in range(1, n_blocks):
            shifts[b] = shifts[b - 1] + spans[b - 1, 1] + BLOCK_GAP_S
        return cls(shifts, spans, shifts[block])

    def restarts(self, times: np.ndarray) -> int:
        """How many times ``times`` (file order) runs back by more than ``CLOCK_RESTART_S``."""
        return int(np.count_nonzero(np.diff(times) < -CLOCK_RESTART_S))

    def place(self, times: np.ndarray) -> np.ndarray | None:
        """``times`` (s, file order) moved block by block as the trials are, or ``None`` when
        their restarts cannot be matched to the trials' blocks."""
        if self.n_blocks == 1 or times.size == 0:
            return times
        cuts = np.flatnonzero(np.diff(times) < -CLOCK_RESTART_S) + 1
        stretches = np.split(np.arange(times.size), cuts)
        if len(stretches) == self.n_blocks:
            blocks = range(self.n_blocks)
        else:  # a series silent through a whole block: the first later block spanning each
            blocks, b = [], 0
            for stretch in stretches:
                lo, hi = times[stretch[0]], times[stretch[-1]]
                while b < self.n_blocks and not (
                    self.spans[b, 0] - BLOCK_GAP_S <= lo and hi <= self.spans[b, 1] + BLOCK_GAP_S
                ):
                    b += 1
                if b == self.n_blocks:
                    return None
                blocks.append(b)
                b += 1
        shift = np.empty(times.size)
        for stretch, b in zip(stretches, blocks, strict=True):
            shift[stretch] = self.shifts[b]
        return times + shift
