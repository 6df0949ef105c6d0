"""``DynamixelArm``: the Koch v1.1 follower on its servo bus, behind the ``Arm`` interface.

Radians in and out through the calibration (the bus speaks ticks). Targets are clipped to
the calibrated joint limits and to ``max_step`` per tick, and what was sent is returned.
Torque goes off on ``close()``, on any bus error, and at interpreter exit. ``tick()`` checks
the bus (one Sync Read), waits for the 20 ms deadline and feeds a watchdog that holds
position when the loop stalls.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from jenkins_env.arm import Arm, validate_joint_vector
from jenkins_env.constants import BIN_S, JOINT_NAMES
from jenkins_env.errors import JenkinsError

from .bus import DEFAULT_LATENCY_MS, ArmOnBus, BusError, sync_read_together
from .calibration import (
    Calibration,
    configure_servos,
    load_calibration,
)
from .control_table import DEFAULT_BAUDRATE, TORQUE_OFF, TORQUE_ON
from .safety import TickClock, Watchdog, require_calibration

DEFAULT_MAX_STEP_RAD = 0.1
"""Largest change of a joint target per 20 ms tick (rad): 5 rad/s."""


class DynamixelArm(ArmOnBus, Arm):
    """The follower arm on ``port``; moves only once a calibration is loaded.

    Args:
        port: serial port of the follower's bus (or an emulator's pty).
        calibration: a calibration file, a ``Calibration``, or None (no motion until
            :meth:`load_calibration`).
        baudrate: bus speed (bit/s).
        max_step: largest target change per tick (rad), a scalar or one per joint.
        watchdog_margin_s: hold position when a tick is this much later than 20 ms.
        retries: bus retries of a read that got no or a corrupted reply.
        latency_ms: the USB adapter's latency timer (see ``MotorBus``).
        home: joint angles (rad) ``reset()`` goes to by default (the model's ``home`` keyframe).
        reset_timeout_s: how long ``reset()`` waits to arrive before raising.
    """

    def __init__(
        self,
        port: str,
        calibration: str | Path | Calibration | None,
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        max_step: float | np.ndarray = DEFAULT_MAX_STEP_RAD,
        watchdog_margin_s: float = 0.03,
        retries: int = 1,
        latency_ms: float = DEFAULT_LATENCY_MS,
        home: np.ndarray | None = None,
        reset_timeout_s: float = 5.0,
    ):
        step = np.broadcast_to(np.asarray(max_step, dtype=float), (len(JOINT_NAMES),)).copy()
        if not np.all(np.isfinite(step) & (step > 0)):
            raise ValueError(f"max_step must be positive and finite, got {max_step}")
        self._max_step = step
        self._home = None if home is None else validate_joint_vector(home, "home")
        self.reset_timeout_s = float(reset_timeout_s)
        self.calibration: Calibration | None = None
        self.clock = TickClock(BIN_S)
        self.watchdog = Watchdog(self._hold, BIN_S, watchdog_margin_s)
        self._last_sent: np.ndarray | None = None
        self.last_joints: np.ndarray | None = None
        self._armed = False

        def setup():
            self.bus.check_models()
            configure_servos(self.bus, None)
            if calibration is not None:
                self.load_calibration(calibration)

        self._connect(
            port, "follower", setup, baudrate=baudrate, retries=retries, latency_ms=latency_ms
        )

    @classmethod
    def connect(cls, port: str, calibration=None, **options) -> DynamixelArm:
        """The follower on ``port`` with ``calibration`` (see the class for the options)."""
        return cls(port, calibration, **options)

    def load_calibration(self, calibration: str | Path | Calibration) -> None:
        """Validate and apply a calibration, then hold the present pose with torque on."""
        calibration = load_calibration(calibration, "follower")
        self._guarded(lambda: self._apply(calibration))

    def _apply(self, calibration: Calibration) -> None:
        calibration.check_bus(self.bus)
        configure_servos(self.bus, calibration)
        self.calibration = calibration
        present = self.bus.sync_read("present_position")
        self.bus.sync_write("goal_position", present)
        self.bus.sync_write("torque_enable", dict.fromkeys(JOINT_NAMES, TORQUE_ON))
        self._armed = True
        self._last_sent = self.calibration.to_radians([present[j] for j in JOINT_NAMES])

    # -- Arm interface --
    @property
    def lower_limits(self) -> np.ndarray:
        require_calibration(self.calibration)
        return self.calibration.lower_limits

    @property
    def upper_limits(self) -> np.ndarray:
        require_calibration(self.calibration)
        return self.calibration.upper_limits

    @property
    def max_step(self) -> np.ndarray:
        return self._max_step.copy()

    def read_joints(self) -> np.ndarray:
        require_calibration(self.calibration)
        present = self._guarded(lambda: self.bus.sync_read("present_position"))
        return self.calibration.to_radians([present[j] for j in JOINT_NAMES])

    def read_joints_with(self, leader) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`read_joints` and ``leader.read_joints()`` (a :class:`LeaderArm`) at once.

        Both Sync Reads go out before either reply is awaited, so the two buses' round trips
        overlap. A failure of the follower's read turns its torque off, as every bus error
        of the follower does; then the failure (the follower's first) is raised.
        """
        require_calibration(self.calibration)
        self._check_open()
        mine, theirs = sync_read_together(
            [(self.bus, "present_position", None), (leader.bus, "present_position", None)]
        )
        if isinstance(mine, BusError):
            self.torque_off()
            raise mine
        if isinstance(theirs, BusError):
            raise theirs
        return (
            self.calibration.to_radians([mine[j] for j in JOINT_NAMES]),
            leader.calibration.to_radians([theirs[j] for j in JOINT_NAMES]),
        )

    def send_targets(self, targets: np.ndarray) -> np.ndarray:
        require_calibration(self.calibration)
        self._check_open()
        if self.watchdog.error is not None:
            error, self.watchdog.error = self.watchdog.error, None
            raise JenkinsError(f"the watchdog could not hold position: {error}") from error
        if not self._armed:
            raise JenkinsError(
                "the follower's torque is off (after a bus error or torque_off()); fix the "
                "cause, then call load_calibration() or connect again to re-arm it"
            )
        sent = self.clip_targets(targets, self._last_sent)
        ticks = dict(zip(JOINT_NAMES, self.calibration.to_ticks(sent).tolist(), strict=True))
        self._guarded(lambda: self.bus.sync_write("goal_position", ticks))
        self._last_sent = sent
        self.watchdog.start()
        return sent.copy()

    def tick(self, check: bool = True) -> None:
        """Check the bus, wait for the 20 ms deadline, then feed the watchdog.

        The check is a Sync Read of the present joints (kept in ``last_joints``): Sync Writes
        get no reply, so without it a servo that stopped answering would go unnoticed.
        ``check=False`` leaves it to the caller, who reads the joints right after the tick
        (:meth:`read_joints_with`, as the hardware env does with the leader's).
        """
        if check and self.calibration is not None:
            self.last_joints = self.read_joints()
        self.clock.wait()
        self.watchdog.feed()

    def reset(self, qpos: np.ndarray | None = None) -> np.ndarray:
        """Step toward ``qpos`` (default ``home``) at ``max_step`` per tick until there."""
        require_calibration(self.calibration)
        if qpos is None and self._home is None:
            from jenkins_env.kinematics import home_pose  # MuJoCo: only when needed

            self._home = home_pose("follower")
        if qpos is None:
            qpos = self._home
        target = np.clip(validate_joint_vector(qpos, "qpos"), self.lower_limits, self.upper_limits)
        deadline = time.monotonic() + self.reset_timeout_s
        while True:
            self.send_targets(target)
            self.tick()
            q = self.read_joints()
            error = np.abs(q - target)
            if np.all(error < 0.02):
                return q
            if time.monotonic() > deadline:
                far = [f"{n} ({e:.3f} rad)" for n, e in zip(JOINT_NAMES, error, strict=True)]
                self.torque_off()
                raise JenkinsError(
                    f"the follower did not reach its reset pose within {self.reset_timeout_s} s; "
                    f"distance per joint: {', '.join(far)}; torque is off: check for obstacles"
                )

    def _before_close(self) -> None:
        """Stop the watchdog and turn torque off (``close`` then closes the port)."""
        self.watchdog.stop()
        self.torque_off(confirm=self._armed)  # already confirmed off after a bus error

    # -- safety --
    def torque_off(self, confirm: bool = True) -> None:
        """Turn every servo's torque off; best effort, never raises.

        One broadcast Sync Write; with ``confirm``, a Sync Read of Torque Enable follows and
        a servo still on (or every servo, when that read fails) gets its own Write. The arm
        stays disarmed (``send_targets`` refuses) until :meth:`load_calibration`.
        """
        self._armed = False
        try:
            self.bus.sync_write("torque_enable", dict.fromkeys(JOINT_NAMES, TORQUE_OFF))
            if not confirm:
                return
            still_on = [j for j, on in self.bus.sync_read("torque_enable").items() if on]
        except BusError:
            still_on = list(JOINT_NAMES) if confirm else []
        for joint in still_on:
            try:
                self.bus.write("torque_enable", joint, TORQUE_OFF)
            except BusError:
                pass

    def _hold(self) -> None:
        """Watchdog action: goal := present position on every servo."""
        present = self._guarded(lambda: self.bus.sync_read("present_position"))
        self._guarded(lambda: self.bus.sync_write("goal_position", present))
        self._last_sent = self.calibration.to_radians([present[j] for j in JOINT_NAMES])

    def _guarded(self, action):
        """Run a bus action; on a bus error turn torque off, then re-raise."""
        self._check_open()
        try:
            return action()
        except BusError:
            self.torque_off()
            raise

    def _check_open(self) -> None:
        if self._closed:
            raise JenkinsError("the follower arm is closed; connect again")
