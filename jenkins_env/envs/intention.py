"""The simulated user: a minimum-jerk plan, and the velocity command that makes the cursor follow it.

Positions are hand-space metres, times seconds, velocities m/s. The task supplies a
*reference path* (for centre-out: a minimum-jerk reach that starts one reaction time
after the go cue). Each step the intention turns it into a plan for the next
``LOOKAHEAD_BINS`` bins and the intended velocity the encoder turns into spikes.

The paper's decay filter leaks the cursor toward the centre
(``c[t+1] = decay * c[t] + v[t] * dt``), so the velocity that moves the cursor onto the
plan is ``v[t] = (p[t+1] - decay * c[t]) / dt``; with ``decay = 1`` it is the plain
finite-difference velocity of the plan.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jenkins_env.constants import BIN_S, LOOKAHEAD_BINS

Path2D = Callable[[np.ndarray], np.ndarray]
"""A path: times (n,) in seconds -> positions (n, 2) in metres."""


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` on ``s`` clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass(frozen=True)
class MinimumJerkReach:
    """A straight minimum-jerk movement from ``start`` to ``end`` over ``[onset_s, onset_s + duration_s]``."""

    start: np.ndarray
    end: np.ndarray
    onset_s: float
    duration_s: float

    def __call__(self, times: np.ndarray) -> np.ndarray:
        s = minimum_jerk((np.asarray(times, dtype=float) - self.onset_s) / self.duration_s)
        return self.start + s[:, None] * (self.end - self.start)


@dataclass(frozen=True)
class IntentionStep:
    """What the simulated user wants in one bin.

    ``lookahead`` (LOOKAHEAD_BINS, 2): intended velocity of this bin and the planned ones
    after it (row 0 is ``intended_velocity``); ``plan`` (LOOKAHEAD_BINS + 1, 2): the planned
    cursor positions from now on (row 0 is the cursor, row 1 is where a perfect decoder puts
    it next).
    """

    lookahead: np.ndarray
    plan: np.ndarray

    @property
    def intended_velocity(self) -> np.ndarray:
        return self.lookahead[0].copy()


class Intention:
    """Plans along a reference path, open loop or correcting the follower's observed error.

    ``feedback``: each step the user plans a movement from where it sees the follower's end
    effector (hand space) that rejoins the reference with time constant ``tau_s``
    (``p[t+k] = r[t+k] + (f[t] - r[t]) * exp(-k dt / tau)``) and asks the cursor to make that
    movement from where the cursor is: the planned cursor path is ``c[t] + p[t+k] - f[t]``.
    Planning from the follower corrects decoding errors the user sees; moving the cursor by
    the planned displacement (not onto the planned position) lets the cursor absorb a steady
    offset between cursor and arm (gravity sag, IK residual), like integral action, instead
    of chasing the arm's lag. ``open_loop``: the cursor path is the reference and the cursor
    is assumed on it (the paper's leader-to-follower replay; the command ignores the arm).
    Intended velocities are clipped to ``+-velocity_limit`` per axis.
    """

    def __init__(
        self,
        mode: str,
        *,
        decay: float,
        tau_s: float,
        velocity_limit: float,
        dt: float = BIN_S,
        lookahead_bins: int = LOOKAHEAD_BINS,
    ):
        if mode not in ("feedback", "open_loop"):
            raise ValueError(f"intention mode must be 'feedback' or 'open_loop', got {mode!r}")
        self.mode = mode
        self.decay = float(decay)
        self.dt = float(dt)
        self.velocity_limit = float(velocity_limit)
        self._offsets = np.arange(lookahead_bins + 1) * self.dt
        self._correction = np.exp(-self._offsets / tau_s)[:, None]
        self.reference: Path2D | None = None

    def reset(self, reference: Path2D) -> None:
        """Start an episode along ``reference``."""
        self.reference = reference

    def step(self, t_s: float, follower: np.ndarray, cursor: np.ndarray) -> IntentionStep:
        """The cursor plan and intended velocities at ``t_s`` for the follower and cursor (hand m)."""
        if self.reference is None:
            raise RuntimeError("call Intention.reset(reference) before step")
        plan = self.reference(t_s + self._offsets)
        if self.mode == "feedback":
            movement = (plan - plan[0]) + (np.asarray(follower, dtype=float) - plan[0]) * (
                self._correction - 1.0
            )
            plan = np.asarray(cursor, dtype=float) + movement
        lookahead = (plan[1:] - self.decay * plan[:-1]) / self.dt
        np.clip(lookahead, -self.velocity_limit, self.velocity_limit, out=lookahead)
        return IntentionStep(lookahead=lookahead, plan=plan)
