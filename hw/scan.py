"""Which servos answer on a port, and the Koch arm they make up (``jenkins hw scan``)."""

from __future__ import annotations

from jenkins_env.constants import JOINT_NAMES

from .bus import MotorBus
from .control_table import (
    ARM_MODELS,
    DEFAULT_BAUDRATE,
    MODEL_NUMBERS,
    SERVO_IDS,
    model_name,
)


def identify_arm(found: dict[int, int]) -> str | None:
    """Which Koch arm (``"follower"``/``"leader"``) the IDs and models found make, if any."""
    for arm, models in ARM_MODELS.items():
        expected = {
            SERVO_IDS[j]: MODEL_NUMBERS[m] for j, m in zip(JOINT_NAMES, models, strict=True)
        }
        if found == expected:
            return arm
    return None


def scan(port: str, baudrate: int = DEFAULT_BAUDRATE) -> dict:
    """Broadcast-ping ``port``; the servos found and the Koch arm they make up."""
    with MotorBus(port, baudrate=baudrate) as bus:
        found = bus.scan()
    return {
        "port": port,
        "baudrate": baudrate,
        "servos": [
            {"id": servo_id, "model_number": number, "model": model_name(number)}
            for servo_id, number in found.items()
        ],
        "koch_arm": identify_arm(found),
    }
