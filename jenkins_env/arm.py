"""The one ``Arm`` interface, implemented by the simulator and by the Dynamixel hardware.

Every public boundary speaks SI units and radians, in the joint order of
:data:`jenkins_env.constants.JOINT_NAMES`.
"""

from __future__ import annotations

import abc

import numpy as np

from jenkins_env.constants import JOINT_NAMES


class Arm(abc.ABC):
    """A Koch v1.1 arm: read joints, command joint targets, advance one 20 ms tick."""

    joint_names: tuple[str, ...] = JOINT_NAMES

    @property
    @abc.abstractmethod
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits (rad), shape (6,)."""

    @property
    @abc.abstractmethod
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits (rad), shape (6,)."""

    @property
    @abc.abstractmethod
    def max_step(self) -> np.ndarray:
        """Largest change of a joint target per tick (rad), shape (6,)."""

    @abc.abstractmethod
    def read_joints(self) -> np.ndarray:
        """Present joint positions (rad), shape (6,), a fresh array."""

    @abc.abstractmethod
    def send_targets(self, targets: np.ndarray) -> np.ndarray:
        """Command joint targets (rad); return what was actually sent after clipping."""

    @abc.abstractmethod
    def tick(self) -> None:
        """Advance one control tick (20 ms): the simulator steps, the hardware waits."""

    @abc.abstractmethod
    def reset(self, qpos: np.ndarray | None = None) -> np.ndarray:
        """Go to ``qpos`` (default: the ``home`` keyframe); return the joint positions."""

    def close(self) -> None:  # noqa: B027 - optional hook, the simulator has nothing to free
        """Release the arm (the hardware turns torque off)."""

    def clip_targets(self, targets: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """Clip ``targets`` to the joint limits and to ``max_step`` away from ``previous``."""
        return clip_to_step_and_limits(
            validate_joint_vector(targets, "targets"),
            previous,
            self.max_step,
            self.lower_limits,
            self.upper_limits,
        )

    def __enter__(self) -> Arm:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def clip_to_step_and_limits(targets, previous, max_step, lower, upper) -> np.ndarray:
    """``targets`` within ``max_step`` of ``previous``, then within ``[lower, upper]`` (rad).

    ``np.clip`` twice, as maximum then minimum (the same values, fewer layers).
    """
    stepped = np.minimum(np.maximum(targets, previous - max_step), previous + max_step)
    return np.minimum(np.maximum(stepped, lower), upper)


def validate_joint_vector(values, what: str = "joint vector") -> np.ndarray:
    """Return ``values`` as a finite float array of shape (6,) or raise ``ValueError``."""
    array = np.asarray(values, dtype=float)
    if array.shape != (len(JOINT_NAMES),):
        raise ValueError(
            f"{what} must have shape ({len(JOINT_NAMES)},) in the order {', '.join(JOINT_NAMES)}; "
            f"got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        bad = [JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(array))]
        raise ValueError(f"{what} is not finite at {', '.join(bad)}: {array.tolist()}")
    return array
