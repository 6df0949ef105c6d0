"""The paper's exponential decay filter that turns decoded velocity into a position."""

from __future__ import annotations

import numpy as np

from jenkins_env.constants import BIN_S, DEFAULT_DECAY


class DecayIntegrator:
    """``p[t] = decay * p[t-1] + v[t] * dt``: leaky integration toward the origin.

    With ``decay = 1`` it is a plain integrator; below 1 it forgets drift with a time
    constant of ``dt / (1 - decay)`` (0.4 s at 0.95 and 20 ms bins). Positions in metres,
    velocities in m/s; works on any trailing shape, e.g. ``(n_envs, 2)``.
    """

    def __init__(self, decay: float = DEFAULT_DECAY, dt: float = BIN_S, shape=(2,)):
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"decay must be in (0, 1], got {decay}")
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.decay = float(decay)
        self.dt = float(dt)
        self.position = np.zeros(shape)

    def reset(self, position=None) -> np.ndarray:
        """Set the position (default: the origin) and return a copy of it."""
        self.position = (
            np.zeros_like(self.position) if position is None else np.array(position, dtype=float)
        )
        return self.position.copy()

    def step(self, velocity) -> np.ndarray:
        """Integrate one bin of ``velocity`` (m/s); return a copy of the new position (m)."""
        self.position = self.decay * self.position + np.asarray(velocity, dtype=float) * self.dt
        return self.position.copy()
