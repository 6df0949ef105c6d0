"""The simulated user: whose hand is the leader arm, who sees the follower late and predicts.

Positions are hand-space metres, times seconds, velocities m/s. The task supplies a
*reference path* (for centre-out: a minimum-jerk reach that starts one reaction time after
the go cue). Each 20 ms bin the user decides its hand velocity for the bin and plans the
``LOOKAHEAD_BINS`` after it; the leader arm is the user's hand and moves by exactly that
velocity, and the encoder turns the planned velocities into spikes (the paper differentiated
the leader's positions the same way).

``open_loop``: the hand replays the reference exactly, whatever the follower does (a pure
replay: the decoded cursor drifts wherever decoding errors take it).

``feedback`` (after the simulated user of Willett et al. 2019, Sci. Rep. 9:8881): the user
sees the follower ``visual_delay_s`` late and compensates the delay with an internal forward
model of the cursor filter driven by its own commands since then (an efference copy), which
predicts where the cursor is now. It then re-plans: the reference plus a correction of the
predicted error that starts from the current error *and velocity* (the hand never restarts
from rest) and vanishes smoothly (a quintic, minimum-jerk boundary profile) over the time
remaining in the current movement, at least ``correction_s``. While the reference rests
(a hold) and the prediction is within ``deadzone_m`` of it, the user is on the target and
intends no correction, so its hand comes to rest.

The hand is bounded to its workspace (``hand_limit_m``, the leader's reach plane): a plan
that would leave it is held at the edge, the look-ahead included, so the encoder only ever
sees movement the leader arm can make.

``live`` (:class:`LiveUser`): the user is a person whose hand is the real leader arm
(``backend="hardware"`` with ``leader_port``); nothing is simulated (see the class).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jenkins_env.constants import BIN_S, LOOKAHEAD_BINS
from jenkins_env.filters import CursorFilterConfig, advance_positions, smooth

Path2D = Callable[[np.ndarray], np.ndarray]
"""A path: times (n,) in seconds -> positions (n, 2) in metres. It may also have
``remaining_s(t)``: seconds until its current movement ends (0 when at rest)."""

INTENTIONS = ("feedback", "open_loop", "live")

DERIVATIVE_STEP_S = 1e-3
"""Step of the central differences that give the reference's velocity and acceleration (s)."""


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` on ``s`` clipped to [0, 1]."""
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


# Quintic bases on s in [0, 1] (coefficients, lowest power first): each starts with one of
# position, rate or acceleration at 1 and the others at 0, and ends at rest (all three 0).
_CORRECTION_BASES = np.array(
    [
        [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
        [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
        [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    ]
)
_BASES_AND_DERIVATIVES = [
    np.polynomial.polynomial.polyder(_CORRECTION_BASES.T, order) for order in range(3)
]
"""Coefficients (lowest power first, one column per basis) of the bases and their d/ds, d2/ds2."""


def correction_bases(horizon_s: float, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three bases and their first two derivatives (in s) at times ``tau`` (s), each
    (len(tau), 3): what :func:`correction` weights, the same for every bin with this horizon."""
    T = float(horizon_s)
    s = np.minimum(np.maximum(np.asarray(tau, dtype=float) / T, 0.0), 1.0)
    powers = np.vander(s, 6, increasing=True)  # (len(tau), 6)
    return tuple(powers[:, : len(c)] @ c for c in _BASES_AND_DERIVATIVES)


def correction(
    error: np.ndarray,
    rate: np.ndarray,
    acceleration: np.ndarray,
    horizon_s: float,
    tau,
    bases: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum-jerk correction and its first two derivatives at times ``tau`` (s).

    It starts from ``error`` (m), ``rate`` (m/s) and ``acceleration`` (m/s^2), each (2,), and
    comes to rest at zero after ``horizon_s`` (zero beyond). Returns three (len(tau), 2) arrays.
    ``bases``: :func:`correction_bases` of ``horizon_s`` and ``tau``, when already made.
    """
    T = float(horizon_s)
    if bases is None:
        bases = correction_bases(T, tau)
    weights = np.stack([error, rate * T, acceleration * T * T])  # (3, 2)
    value, rate, acceleration = (basis @ weights / T**order for order, basis in enumerate(bases))
    return value, rate, acceleration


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

    def remaining_s(self, t_s: float) -> float:
        if t_s < self.onset_s:
            return 0.0
        return max(0.0, self.onset_s + self.duration_s - t_s)


@dataclass(frozen=True)
class IntentionStep:
    """What the simulated user does in one bin (hand space).

    ``lookahead`` (LOOKAHEAD_BINS, 2) m/s: the hand velocity of this bin and the planned ones
    after it (row 0 is ``intended_velocity``); ``hand`` (2,) m: where the hand (the leader)
    is at the end of this bin; ``predicted_cursor`` (2,) m: where the user believes the
    follower is now; ``seen_follower`` (2,) m: the follower as the user sees it (late).
    """

    lookahead: np.ndarray
    hand: np.ndarray
    predicted_cursor: np.ndarray
    seen_follower: np.ndarray

    @property
    def intended_velocity(self) -> np.ndarray:
        return self.lookahead[0].copy()


@dataclass(frozen=True)
class UserConfig:
    """The simulated user's settings (see the module docstring); seconds, metres, m/s."""

    mode: str = "feedback"
    visual_delay_s: float = 0.2
    correction_s: float = 0.3
    deadzone_m: float = 0.01
    velocity_limit: float = 1.5
    hand_limit_m: float = np.inf

    def __post_init__(self):
        if self.mode not in INTENTIONS:
            raise ValueError(f"intention must be one of {INTENTIONS}, got {self.mode!r}")
        if not self.visual_delay_s >= 0:
            raise ValueError(f"visual_delay_s must be >= 0 s, got {self.visual_delay_s}")
        if not self.correction_s > 0:
            raise ValueError(f"correction_s must be positive (s), got {self.correction_s}")


class Intention:
    """The simulated user of one episode: plans each bin from what it sees (see the module)."""

    def __init__(
        self,
        config: UserConfig,
        cursor_filter: CursorFilterConfig,
        dt: float = BIN_S,
        lookahead_bins: int = LOOKAHEAD_BINS,
    ):
        self.config = config
        self.cursor_filter = cursor_filter
        self.dt = float(dt)
        self.delay_bins = int(round(config.visual_delay_s / self.dt))
        self._offsets = np.arange(lookahead_bins + 1) * self.dt
        self._bases_horizon: float | None = None
        self._bases = None
        around_next = self.dt + np.array([-DERIVATIVE_STEP_S, 0.0, DERIVATIVE_STEP_S])
        self._around_now_and_next = np.concatenate([around_next - self.dt, around_next])
        self.reference: Path2D | None = None
        self.hand = np.zeros(2)
        self.velocity = np.zeros(2)
        self.acceleration = np.zeros(2)
        self._seen: deque = deque(maxlen=self.delay_bins + 1)
        self._commands: deque = deque(maxlen=self.delay_bins)
        self._smoothed: deque = deque(maxlen=self.delay_bins + 1)

    def reset(self, reference: Path2D) -> None:
        """Start an episode along ``reference``, the hand at rest where the reference starts."""
        self.reference = reference
        self.hand = reference(np.zeros(1))[0].astype(float)
        self.velocity = np.zeros(2)
        self.acceleration = np.zeros(2)
        self._seen.clear()
        self._commands.clear()
        self._smoothed.clear()
        self._smoothed.append(np.zeros(2))

    def step(self, t_s: float, follower: np.ndarray, leader=None) -> IntentionStep:
        """The user's bin at ``t_s`` with the follower at ``follower`` now (hand m).

        ``leader``, the leader arm's measured position, is not needed: the simulated hand is
        where the plan put it.
        """
        if self.reference is None:
            raise RuntimeError("call Intention.reset(reference) before step")
        reference = self.reference(t_s + self._offsets)
        self._seen.append(np.array(follower, dtype=float))
        seen = self._seen[0]
        if self.config.mode == "open_loop":
            predicted = reference[0]
            lookahead = np.diff(reference, axis=0) / self.dt
            self.hand = reference[0].copy()
        else:
            predicted = self._predict_cursor(seen)
            plan = reference + self._correct(t_s, reference, predicted)
            lookahead = (plan[1:] - self.cursor_filter.decay * plan[:-1]) / self.dt
        limit = self.config.velocity_limit
        np.minimum(np.maximum(lookahead, -limit, out=lookahead), limit, out=lookahead)
        bound = self.config.hand_limit_m
        planned = self.hand + np.cumsum(lookahead, axis=0) * self.dt
        if np.any(np.abs(planned) > bound):
            # The hand cannot leave its workspace, so neither does its plan: the encoder must
            # not see a push the hand cannot make (at the edge it would decode as movement).
            np.minimum(np.maximum(planned, -bound, out=planned), bound, out=planned)
            lookahead[1:] = np.diff(planned, axis=0) / self.dt
        hand = planned[0].copy()  # self.hand + lookahead[0] * dt, bounded
        lookahead[0] = (hand - self.hand) / self.dt
        self.hand = hand
        self._remember(lookahead[0])
        return IntentionStep(lookahead, hand.copy(), predicted.copy(), seen.copy())

    def _predict_cursor(self, seen: np.ndarray) -> np.ndarray:
        """The forward model: the seen follower advanced by the user's own commands since.

        ``_smoothed[i + 1]`` is the filter velocity after ``_commands[i]`` (see
        :meth:`_remember`), so only the position update is left to repeat.
        """
        return advance_positions(
            self.cursor_filter, seen, itertools.islice(self._smoothed, 1, None)
        )

    def _correct(self, t_s: float, reference: np.ndarray, predicted: np.ndarray) -> np.ndarray:
        """(LOOKAHEAD_BINS + 1, 2): the planned offset from the reference, from now on.

        Also carries the plan's velocity and acceleration at the next bin over to the next plan.
        """
        ref_velocity, ref_acceleration = self._reference_derivatives(t_s)
        error = predicted - reference[0]
        at_rest = not (reference[1] - reference[0]).any()
        if at_rest and math.sqrt(error @ error) <= self.config.deadzone_m:  # np.linalg.norm
            error = np.zeros(2)
        remaining = getattr(self.reference, "remaining_s", lambda t: 0.0)(t_s)
        horizon = max(remaining, self.config.correction_s)
        if horizon != self._bases_horizon:  # the same horizon, the same bases (holds, tracking)
            self._bases = correction_bases(horizon, self._offsets)
            self._bases_horizon = horizon
        offsets, rates, accelerations = correction(
            error,
            self.velocity - ref_velocity[0],
            self.acceleration - ref_acceleration[0],
            horizon,
            self._offsets,
            self._bases,
        )
        self.velocity = ref_velocity[1] + rates[1]
        self.acceleration = ref_acceleration[1] + accelerations[1]
        return offsets

    def _reference_derivatives(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference's velocity and acceleration (2, 2) now and one bin ahead (central differences)."""
        h = DERIVATIVE_STEP_S
        times = t_s + self._around_now_and_next
        points = self.reference(times).reshape(2, 3, 2)
        velocity = (points[:, 2] - points[:, 0]) / (2 * h)
        acceleration = (points[:, 2] - 2 * points[:, 1] + points[:, 0]) / (h * h)
        return velocity, acceleration

    def _remember(self, command: np.ndarray) -> None:
        """Keep the commands and modelled filter velocities the forward model needs."""
        if self.delay_bins == 0:
            return
        self._commands.append(command.copy())
        self._smoothed.append(smooth(self.cursor_filter, self._smoothed[-1], command))


class LiveUser:
    """A person moving the real leader arm: the user's hand is measured, not planned.

    Each bin the intended velocity is the leader's velocity over the last bin (its measured
    positions, forward kinematics in hand space, differenced over ``dt``), zero on the first
    bin. The future is unknown, so the look-ahead holds that velocity for all
    ``lookahead_bins`` ("keep going like this"; the encoder was trained with held
    look-aheads too). It is not clipped to the action bounds: it is what the hand did. The
    person sees the follower directly, so ``seen_follower`` and ``predicted_cursor`` are
    the follower now.
    """

    def __init__(self, dt: float = BIN_S, lookahead_bins: int = LOOKAHEAD_BINS):
        self.dt = float(dt)
        self.lookahead_bins = int(lookahead_bins)
        self.hand: np.ndarray | None = None

    def reset(self, reference: Path2D | None = None) -> None:
        """Start an episode; the task's ``reference`` is not followed (the person decides)."""
        self.hand = None

    def step(self, t_s: float, follower: np.ndarray, leader: np.ndarray) -> IntentionStep:
        """The bin at ``t_s``: ``leader`` is the hand's measured position now (hand m)."""
        if leader is None:
            raise ValueError("the live user's hand is the leader arm: pass its measured position")
        hand = np.array(leader, dtype=float)
        velocity = np.zeros(2) if self.hand is None else (hand - self.hand) / self.dt
        self.hand = hand
        lookahead = np.tile(velocity, (self.lookahead_bins, 1))
        seen = np.array(follower, dtype=float)
        return IntentionStep(lookahead, hand.copy(), seen.copy(), seen)


def make_user(config: UserConfig, cursor_filter: CursorFilterConfig) -> Intention | LiveUser:
    """The user ``config.mode`` names: a simulated :class:`Intention` or the :class:`LiveUser`."""
    if config.mode == "live":
        return LiveUser()
    return Intention(config, cursor_filter)
