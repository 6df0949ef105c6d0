"""Koch v1.1 calibration: ticks <-> radians per joint, its JSON file, the procedure.

LeRobot's procedure: with torque off, place the arm at mid-range and set each servo's Homing
Offset to ``2047 - present position`` (so mid-range reads 2047 ticks), then sweep every
joint through its range to record the lowest and highest present position.

Joint angles are in the MuJoCo model's convention, so FK and IK apply to the real arm:
``q = mid_range_rad + direction * (present - 2047) * 2 pi / 4096``, where ``mid_range_rad``
is the model's angle at the physical mid-range (by default the middle of the model's joint
range) and ``direction`` is -1 for a servo mounted against the model's joint axis. The swept
range gives the joint limits. One JSON file per arm; loading it checks the IDs and models.
"""

from __future__ import annotations

import functools
import json
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jenkins_env.constants import JOINT_NAMES
from jenkins_env.errors import JenkinsError
from jenkins_env.resources import cache_dir

from .bus import MotorBus
from .control_table import (
    ARM_MODELS,
    CENTER_TICKS,
    MODEL_NUMBERS,
    OPERATING_MODES,
    SERVO_IDS,
    TICKS_PER_REV,
    TORQUE_OFF,
    arm_models,
)

FORMAT = "jenkins-env koch calibration"
VERSION = 1
MIN_RANGE_TICKS = 100
"""A joint swept through fewer ticks than this (about 9 degrees) was not moved."""

RAD_PER_TICK = 2.0 * np.pi / TICKS_PER_REV


class CalibrationError(JenkinsError, ValueError):
    """A calibration file is missing, malformed, or does not match the arm on the bus."""


@dataclass(frozen=True)
class JointCalibration:
    """Calibration of one servo: its homing offset and swept range (ticks after homing)."""

    joint: str
    servo_id: int
    model: str
    homing_offset: int
    range_min: int
    range_max: int
    mid_range_rad: float = 0.0
    direction: int = 1


@dataclass(frozen=True)
class Calibration:
    """A calibrated Koch arm: one :class:`JointCalibration` per joint, in joint order."""

    arm: str
    joints: tuple[JointCalibration, ...]

    @property
    def lower_limits(self) -> np.ndarray:
        """Lowest swept joint angle (rad), shape (6,)."""
        return self._swept_ends.min(axis=0)

    @property
    def upper_limits(self) -> np.ndarray:
        """Highest swept joint angle (rad), shape (6,)."""
        return self._swept_ends.max(axis=0)

    @functools.cached_property
    def _swept_ends(self) -> np.ndarray:
        """Joint angles (rad) of the swept range's ends, (2, 6); a calibration never changes."""
        return self.to_radians(
            [[j.range_min for j in self.joints], [j.range_max for j in self.joints]]
        )

    def to_radians(self, ticks) -> np.ndarray:
        """Joint angles (rad) of present positions after homing (ticks, last axis 6)."""
        offset = np.asarray(ticks, dtype=float) - CENTER_TICKS
        return self._mid + self._direction * offset * RAD_PER_TICK

    def to_ticks(self, radians) -> np.ndarray:
        """Goal positions (integer ticks after homing) of joint angles (rad, last axis 6)."""
        offset = (np.asarray(radians, dtype=float) - self._mid) * self._direction / RAD_PER_TICK
        return np.rint(offset + CENTER_TICKS).astype(np.int64)

    @functools.cached_property
    def _mid(self) -> np.ndarray:
        return np.array([j.mid_range_rad for j in self.joints])

    @functools.cached_property
    def _direction(self) -> np.ndarray:
        return np.array([j.direction for j in self.joints], dtype=float)

    @property
    def homing_offsets(self) -> dict[str, int]:
        return {j.joint: j.homing_offset for j in self.joints}

    def summary(self) -> dict[str, dict]:
        """Per joint: the homing offset and the swept range in ticks and degrees."""
        return {
            j.joint: {
                "homing_offset": j.homing_offset,
                "range_ticks": [j.range_min, j.range_max],
                "range_deg": [round(float(np.degrees(lo)), 1), round(float(np.degrees(hi)), 1)],
            }
            for j, lo, hi in zip(self.joints, self.lower_limits, self.upper_limits, strict=True)
        }

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "arm": self.arm,
            "joints": {
                j.joint: {
                    "id": j.servo_id,
                    "model": j.model,
                    "model_number": MODEL_NUMBERS[j.model],
                    "homing_offset": j.homing_offset,
                    "range_min": j.range_min,
                    "range_max": j.range_max,
                    "mid_range_rad": j.mid_range_rad,
                    "direction": j.direction,
                }
                for j in self.joints
            },
        }

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    def check_bus(self, bus: MotorBus) -> None:
        """Ping every servo; raise naming the first one missing or of another model."""
        for joint in self.joints:
            found = bus.ping(joint.servo_id)
            if found != MODEL_NUMBERS[joint.model]:
                raise CalibrationError(
                    f"servo {joint.servo_id} ({joint.joint}) on {bus.port} has model number "
                    f"{found}, but the {self.arm} calibration expects a {joint.model} "
                    f"({MODEL_NUMBERS[joint.model]}): is the {self.arm} arm on this port?"
                )


def default_calibration_path(arm: str) -> Path:
    """Where ``jenkins calibrate`` writes ``arm``'s file unless told otherwise."""
    arm_models(arm)
    return cache_dir() / "calibration" / f"koch_{arm}.json"


def load_calibration(source: str | Path | Calibration, arm: str | None = None) -> Calibration:
    """Read and validate a calibration file (or pass a ``Calibration`` through, validated)."""
    if isinstance(source, Calibration):
        calibration = source
    else:
        calibration = _parse(Path(source))
    if arm is not None and calibration.arm != arm:
        raise CalibrationError(
            f"the calibration is for the {calibration.arm} arm, not the {arm}; "
            f"run `jenkins calibrate --port PORT --arm {arm}`"
        )
    _validate(calibration)
    return calibration


def _parse(path: Path) -> Calibration:
    hint = "run `jenkins calibrate --port PORT --arm follower|leader --out FILE` to make one"
    if not path.is_file():
        raise CalibrationError(f"no calibration file at {path}; {hint}")
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"{path} is not a JSON calibration file ({exc}); {hint}") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CalibrationError(f"{path} is not a {FORMAT} file; {hint}")
    if raw.get("version") != VERSION:
        raise CalibrationError(f"{path} has version {raw.get('version')}, expected {VERSION}")
    arm = raw.get("arm")
    if arm not in ARM_MODELS:
        raise CalibrationError(f"{path}: arm is {arm!r}; valid: {', '.join(ARM_MODELS)}")
    entries = raw.get("joints")
    if not isinstance(entries, dict) or set(entries) != set(JOINT_NAMES):
        found = sorted(entries) if isinstance(entries, dict) else entries
        raise CalibrationError(
            f"{path}: joints must be exactly {', '.join(JOINT_NAMES)}; found {found}"
        )
    joints = []
    for name in JOINT_NAMES:
        entry = entries[name]
        try:
            joints.append(
                JointCalibration(
                    joint=name,
                    servo_id=_integer(entry["id"]),
                    model=str(entry["model"]),
                    homing_offset=_integer(entry["homing_offset"]),
                    range_min=_integer(entry["range_min"]),
                    range_max=_integer(entry["range_max"]),
                    mid_range_rad=_number(entry["mid_range_rad"]),
                    direction=_integer(entry["direction"]),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(
                f"{path}: joint {name} needs integer id, homing_offset, range_min, range_max, "
                f"direction, a number mid_range_rad and a model name ({exc!r})"
            ) from None
    return Calibration(arm, tuple(joints))


def _integer(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{value!r} is not an integer")
    return value


def _number(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ValueError(f"{value!r} is not a finite number")
    return float(value)


def _validate(calibration: Calibration) -> None:
    models = arm_models(calibration.arm)
    names = tuple(j.joint for j in calibration.joints)
    if names != JOINT_NAMES:
        raise CalibrationError(f"calibration joints {names} are not {JOINT_NAMES}")
    for joint, model in zip(calibration.joints, models, strict=True):
        where = f"{calibration.arm} {joint.joint}"
        if joint.servo_id != SERVO_IDS[joint.joint]:
            raise CalibrationError(
                f"{where}: servo ID {joint.servo_id}, but the Koch {joint.joint} is ID "
                f"{SERVO_IDS[joint.joint]} (IDs 1..6 in joint order)"
            )
        if joint.model != model:
            raise CalibrationError(f"{where}: model {joint.model!r}, but the Koch has a {model}")
        if joint.direction not in (1, -1):
            raise CalibrationError(f"{where}: direction must be 1 or -1, got {joint.direction}")
        if joint.range_max - joint.range_min < MIN_RANGE_TICKS:
            raise CalibrationError(
                f"{where}: range {joint.range_min}..{joint.range_max} ticks is under "
                f"{MIN_RANGE_TICKS}; recalibrate and sweep the joint through its range"
            )
        if not joint.range_min <= CENTER_TICKS <= joint.range_max:
            raise CalibrationError(
                f"{where}: mid-range ({CENTER_TICKS} ticks) lies outside the swept range "
                f"{joint.range_min}..{joint.range_max}; recalibrate"
            )


def configure_servos(bus: MotorBus, calibration: Calibration | None) -> None:
    """Torque off, then LeRobot's Koch settings: return delay 0, operating modes, homing.

    EEPROM registers are written only when they differ, to spare the servos' flash.
    """
    bus.sync_write("torque_enable", {j: TORQUE_OFF for j in JOINT_NAMES})
    wanted = {"return_delay_time": dict.fromkeys(JOINT_NAMES, 0)}
    wanted["operating_mode"] = dict(zip(JOINT_NAMES, OPERATING_MODES, strict=True))
    if calibration is not None:
        wanted["homing_offset"] = calibration.homing_offsets
    for name, values in wanted.items():
        present = bus.sync_read(name)
        for joint, value in values.items():
            if present[joint] != value:
                bus.write(name, joint, value)


class ConsolePrompter:
    """Asks a person at the terminal; Enter confirms."""

    def confirm(self, message: str) -> None:
        input(f"{message} [Enter] ")

    def until_confirmed(self, message: str) -> threading.Event:
        """An event set when the person presses Enter (read on a daemon thread)."""
        done = threading.Event()
        print(f"{message} [Enter when done]", file=sys.stderr, flush=True)

        def wait():
            try:
                sys.stdin.readline()
            finally:
                done.set()

        threading.Thread(target=wait, name="calibration-input", daemon=True).start()
        return done


class ScriptedPrompter:
    """Non-interactive prompts: confirms at once, and ends the sweep after ``sweep_s``.

    ``on_step(step)`` runs before each step ("center", then "sweep"), e.g. a test moving the
    emulated arm.
    """

    def __init__(self, sweep_s: float, on_step: Callable[[str], None] | None = None):
        if sweep_s <= 0:
            raise ValueError(f"sweep_s must be positive, got {sweep_s}")
        self.sweep_s = float(sweep_s)
        self.on_step = on_step
        self._steps = iter(("center", "sweep"))

    def _step(self) -> None:
        step = next(self._steps, "done")
        if self.on_step is not None:
            self.on_step(step)

    def confirm(self, message: str) -> None:
        self._step()

    def until_confirmed(self, message: str) -> threading.Event:
        self._step()
        done = threading.Event()
        timer = threading.Timer(self.sweep_s, done.set)
        timer.daemon = True
        timer.start()
        return done


def model_mid_range(arm: str) -> np.ndarray:
    """Middle of each joint's range in the MuJoCo model of ``arm`` (rad)."""
    from jenkins_env.kinematics import joint_limits  # MuJoCo: only when calibrating

    lower, upper = joint_limits(arm)
    return (lower + upper) / 2.0


def calibrate(
    bus: MotorBus,
    arm: str,
    prompter,
    mid_range_rad=None,
    directions=None,
    poll_s: float = 0.01,
) -> Calibration:
    """Run the two-step procedure on an open bus holding ``arm``; torque stays off.

    ``mid_range_rad`` (default :func:`model_mid_range`) and ``directions`` (default all 1)
    map ticks to the model's joint angles (see the module docstring).
    """
    directions = (1,) * len(JOINT_NAMES) if directions is None else tuple(directions)
    models = arm_models(arm)
    mids = model_mid_range(arm) if mid_range_rad is None else np.asarray(mid_range_rad, float)
    bus.check_models()
    configure_servos(bus, None)
    for joint in JOINT_NAMES:
        bus.write("homing_offset", joint, 0)
    prompter.confirm(f"Move the {arm} arm to the middle of every joint's range (gripper half open)")
    present = bus.sync_read("present_position")
    offsets = {j: CENTER_TICKS - present[j] for j in JOINT_NAMES}
    for joint, offset in offsets.items():
        bus.write("homing_offset", joint, offset)
    low = dict.fromkeys(JOINT_NAMES, CENTER_TICKS)
    high = dict.fromkeys(JOINT_NAMES, CENTER_TICKS)
    done = prompter.until_confirmed("Move every joint through its whole range")
    while not done.is_set():
        for joint, ticks in bus.sync_read("present_position").items():
            low[joint], high[joint] = min(low[joint], ticks), max(high[joint], ticks)
        time.sleep(poll_s)
    narrow = [j for j in JOINT_NAMES if high[j] - low[j] < MIN_RANGE_TICKS]
    if narrow:
        raise CalibrationError(
            f"these joints moved less than {MIN_RANGE_TICKS} ticks during the sweep: "
            f"{', '.join(narrow)}; run the calibration again and move each through its range"
        )
    joints = tuple(
        JointCalibration(j, SERVO_IDS[j], m, offsets[j], low[j], high[j], float(mid), int(d))
        for j, m, mid, d in zip(JOINT_NAMES, models, mids, directions, strict=True)
    )
    return load_calibration(Calibration(arm, joints), arm)
