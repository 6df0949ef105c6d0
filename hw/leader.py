"""The Koch v1.1 leader arm: six XL330-M077 read in radians, torque off, gripper as trigger."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jenkins_env.constants import JOINT_NAMES

from .bus import DEFAULT_LATENCY_MS, ArmOnBus
from .calibration import (
    Calibration,
    configure_servos,
    load_calibration,
)
from .control_table import DEFAULT_BAUDRATE


class LeaderArm(ArmOnBus):
    """Reads the leader's joint angles through its calibration; never moves it.

    Every servo stays torque off (a person moves the arm); the gripper joint reads as a
    trigger in [0, 1] across its calibrated range.
    """

    def __init__(
        self,
        port: str,
        calibration: str | Path | Calibration,
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        retries: int = 1,
        latency_ms: float = DEFAULT_LATENCY_MS,
    ):
        self.calibration = load_calibration(calibration, "leader")

        def setup():
            self.calibration.check_bus(self.bus)
            configure_servos(self.bus, self.calibration)

        self._connect(
            port, "leader", setup, baudrate=baudrate, retries=retries, latency_ms=latency_ms
        )

    @classmethod
    def connect(cls, port: str, calibration, **options) -> LeaderArm:
        return cls(port, calibration, **options)

    def read_joints(self) -> np.ndarray:
        """Present joint angles (rad), shape (6,)."""
        present = self.bus.sync_read("present_position")
        return self.calibration.to_radians([present[j] for j in JOINT_NAMES])

    def trigger(self, joints: np.ndarray) -> float:
        """How far the gripper trigger is pulled in ``joints``: 0 at its low end, 1 at its high."""
        low, high = self.calibration.lower_limits[-1], self.calibration.upper_limits[-1]
        return float(np.clip((joints[-1] - low) / (high - low), 0.0, 1.0))
