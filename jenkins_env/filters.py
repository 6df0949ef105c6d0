"""The cursor filter: decoded velocity -> smoothed, scaled velocity -> cursor position.

One bin of ``dt`` seconds::

    v_s = alpha * v_s + (1 - alpha) * gain * v      alpha = exp(-dt / smoothing_s)
    p   = clip(decay * p + v_s * dt, -limit, limit)

Positions in metres, velocities in m/s (hand space). The BCI setting is exact integration
(``decay = 1``) of a lightly smoothed velocity, as in velocity Kalman filters whose state
model integrates position exactly and smooths velocity (BMI3D: velocity decays 0.8 per
100 ms; the simulated user of Willett et al. 2019, Sci. Rep. 9:8881: a first-order velocity
smoother, then an integrator). The paper's filter is ``decay = 0.95`` without smoothing: the
cursor leaks toward the centre with a time constant ``dt / (1 - decay)`` (0.4 s at 20 ms
bins), which forgets drift but needs a steady outward command to hold away from the centre.
Works on any trailing shape, e.g. ``(n_envs, 2)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from jenkins_env.constants import BIN_S

PAPER_DECAY: float = 0.95
"""The paper's position decay (the original code used 0.9)."""


@dataclass(frozen=True)
class CursorFilterConfig:
    """The filter's named parameters (see the module docstring).

    ``smoothing_s``: time constant of the velocity smoother (s; 0 = none); ``gain``: output
    gain on the decoded velocity; ``decay``: position decay per bin (1 = exact integration);
    ``limit_m``: the cursor stays within ``+-limit_m`` per axis (the workspace bounds);
    ``dt``: bin width (s).
    """

    smoothing_s: float = 0.0
    gain: float = 1.0
    decay: float = 1.0
    limit_m: float = math.inf
    dt: float = BIN_S

    def __post_init__(self):
        if not (math.isfinite(self.smoothing_s) and self.smoothing_s >= 0):
            raise ValueError(f"smoothing_s must be a finite number >= 0 s, got {self.smoothing_s}")
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"gain must be a positive finite number, got {self.gain}")
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"decay must be in (0, 1] (1 = exact integration), got {self.decay}")
        if not self.limit_m > 0:
            raise ValueError(f"limit_m must be positive (m), got {self.limit_m}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {self.dt}")

    @functools.cached_property
    def alpha(self) -> float:
        """The smoother's weight on its previous velocity per bin."""
        return math.exp(-self.dt / self.smoothing_s) if self.smoothing_s > 0 else 0.0


class CursorFilter:
    """The filter's state (position and smoothed velocity) for one cursor or a batch of them."""

    def __init__(self, config: CursorFilterConfig | None = None, shape=(2,)):
        self.config = config or CursorFilterConfig()
        self.position = np.zeros(shape)
        self.velocity = np.zeros(shape)

    def reset(self, position=None) -> np.ndarray:
        """Rest at ``position`` (default: the origin); return a copy of it."""
        self.position = (
            np.zeros_like(self.position) if position is None else np.array(position, dtype=float)
        )
        self.velocity = np.zeros_like(self.position)
        return self.position.copy()

    def step(self, velocity) -> np.ndarray:
        """Filter one bin of decoded ``velocity`` (m/s); return a copy of the new position (m)."""
        self.position, self.velocity = advance(self.config, self.position, self.velocity, velocity)
        return self.position.copy()


def advance(config: CursorFilterConfig, position, smoothed, velocity):
    """One bin of the filter from state ``(position, smoothed)``: the next ``(position, smoothed)``.

    The one implementation of the update, shared by :class:`CursorFilter` and by the simulated
    user's forward model of it (:func:`advance_positions` repeats its position update).
    """
    smoothed = smooth(config, smoothed, velocity)
    limit = config.limit_m
    position = np.minimum(np.maximum(config.decay * position + smoothed * config.dt, -limit), limit)
    return position, smoothed


def smooth(config: CursorFilterConfig, smoothed, velocity) -> np.ndarray:
    """:func:`advance`'s velocity update alone: the next smoothed velocity (m/s)."""
    alpha = config.alpha
    return alpha * smoothed + (1.0 - alpha) * config.gain * np.asarray(velocity, dtype=float)


def advance_positions(config: CursorFilterConfig, position, smoothed_velocities) -> np.ndarray:
    """The position (2,) after one bin per smoothed velocity (2,) in ``smoothed_velocities``.

    :func:`advance`'s position update (``clip(decay * p + v_s * dt)``) repeated, computed
    per axis on Python floats: the same operations on the same float64 values, so the same
    bits, at a fraction of the cost of numpy calls on two numbers.
    """
    decay, dt, limit = config.decay, config.dt, config.limit_m
    x, y = np.asarray(position, dtype=float).tolist()
    for smoothed in smoothed_velocities:
        sx, sy = smoothed.tolist()
        x = min(max(decay * x + sx * dt, -limit), limit)
        y = min(max(decay * y + sy * dt, -limit), limit)
    return np.array([x, y])
