"""Constants every part of jenkins-env shares: timing, the joint-name table, data shapes.

Timing: one 20 ms bin of neural data is one control tick is one env step. MuJoCo
advances it in ``PHYSICS_SUBSTEPS`` steps of ``PHYSICS_TIMESTEP_S``.
"""

from __future__ import annotations

BIN_S: float = 0.02
"""Width of one spike-count bin, one control tick and one env step (s)."""

CONTROL_HZ: float = 1.0 / BIN_S
"""Control and neural sampling rate (Hz): 50."""

PHYSICS_TIMESTEP_S: float = 0.002
"""MuJoCo integrator timestep (s)."""

PHYSICS_SUBSTEPS: int = 10
"""MuJoCo steps per control tick."""

LOOKAHEAD_BINS: int = 40
"""Bins of planned velocity the encoder sees ahead of the current bin (800 ms)."""

DECODER_WINDOW_BINS: int = 50
"""Bins of spiking history the paper's MLP decoder reads (1 s)."""

SHIPPED_DECODERS: tuple[str, ...] = ("mlp", "ridge", "kalman", "gru")
"""The decoder kinds shipped in ``models/decoder/`` (the keys of ``decoders.DECODERS``),
named here so the command layer can list them without importing torch."""

COUNT_CLASSES: int = 9
"""Spike-count classes of the encoder: 0, 1, ..., 7 and 8-or-more."""

N_UNITS_JENKINS: int = 192
"""Threshold-crossing units per Jenkins session in DANDI 000070."""

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow_flex",
    "wrist_flex",
    "wrist_roll",
    "gripper",
)
"""The one joint-name table (LeRobot's Koch names) for MJCF joints, actuators and servos."""


def check_timing(model_timestep_s: float, substeps: int = PHYSICS_SUBSTEPS) -> None:
    """Raise ``ValueError`` unless ``substeps`` MuJoCo steps of ``model_timestep_s`` make one bin."""
    if abs(model_timestep_s - PHYSICS_TIMESTEP_S) > 1e-12:
        raise ValueError(
            f"MuJoCo timestep is {model_timestep_s} s but jenkins-env needs {PHYSICS_TIMESTEP_S} s; "
            'set <option timestep="0.002"/> in the scene file'
        )
    if abs(model_timestep_s * substeps - BIN_S) > 1e-12:
        raise ValueError(
            f"{substeps} substeps of {model_timestep_s} s do not make one {BIN_S} s bin"
        )


assert abs(PHYSICS_TIMESTEP_S * PHYSICS_SUBSTEPS - BIN_S) < 1e-12
