"""Teleoperation: the env's closed loop on the real arms, the user's hand the live leader.

Teleoperation is ``JenkinsReach-v0`` with ``backend="hardware", intention="live"``
(:class:`jenkins_env.envs.intention.LiveUser`, :class:`jenkins_env.envs.plant.HardwarePlant`)
and the decoder driven by the evaluation runner's episode loop
(:func:`jenkins_env.evaluation.runner.run_wave`): the same loop as every evaluation, nothing
of it here. Each 20 ms tick the env reads both arms (one Sync Read each, sent together: the
follower's checks its bus, and the two round trips overlap), encodes the leader's hand-space
velocity over the last bin (forward kinematics; the 40-bin look-ahead holds it, since nobody
knows the future) into one bin of spike counts, the decoder decodes them back, the cursor
filter (:mod:`jenkins_env.filters`; ``--decay 0.95 --smoothing 0`` gives the paper's)
integrates the decoded velocity, IK turns the cursor into the follower's joint targets (one
Sync Write, the gripper following the leader's trigger) and the follower's tick waits for
the deadline. The episode has no task (its path rests at the centre); it
ends after ``seconds`` or on Ctrl-C, and torque goes off on any exit. The command is
:mod:`jenkins_env.commands.teleop`.
"""

from __future__ import annotations

import math
import signal
import sys
import threading

import numpy as np
from tqdm import tqdm

from jenkins_env.constants import BIN_S
from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation.controllers import Controller
from jenkins_env.evaluation.metrics import r2_score

ENV_ID = "JenkinsReach-v0"


def at_centre(times: np.ndarray) -> np.ndarray:
    """The teleoperation episode's path: the centre at all times (hand m); no task to do."""
    return np.zeros((len(np.atleast_1d(times)), 2))


def make_envs(leader_port: str, follower_port: str, **settings):
    """The vector env of one hardware loop whose user is the live leader.

    ``settings``: further ``gym.make`` keywords (calibrations, ``encoder``, ``decay``,
    ``smoothing_s``, ``latency_ms``, ``baudrate``, ...). Both arms are connected; the
    follower moves only once the env is reset.
    """
    import gymnasium as gym

    import jenkins_env.envs.registration as registration

    registration.register_envs()
    return gym.make_vec(
        ENV_ID,
        num_envs=1,
        vectorization_mode="vector_entry_point",
        backend="hardware",
        intention="live",
        leader_port=leader_port,
        follower_port=follower_port,
        **settings,
    )


def plant_of(envs):
    """The :class:`jenkins_env.envs.plant.HardwarePlant` of ``envs`` (from :func:`make_envs`)."""
    return envs.unwrapped.loops[0].plant


class DeferredInterrupt:
    """Within ``with``: the first Ctrl-C only sets ``requested``; a second interrupts at once.

    A loop that checks ``requested`` between ticks then stops there, never inside a bus
    transaction (one cut in half can leave the port unusable for the torque-off that
    follows). It takes over only Python's default Ctrl-C handler, in the main thread.
    """

    def __init__(self):
        self.requested = False
        self._installed = False

    def __enter__(self) -> DeferredInterrupt:
        in_main = threading.current_thread() is threading.main_thread()
        if in_main and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, self._request)
            self._installed = True
        return self

    def _request(self, signum, frame) -> None:
        self.requested = True
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def __exit__(self, *exc_info) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)


class _TickBoundary(Controller):
    """``controller`` between two ticks: advances ``bar``; stops the loop on a Ctrl-C request."""

    def __init__(self, controller: Controller, bar: tqdm, interrupt: DeferredInterrupt):
        self.controller, self.bar, self.interrupt = controller, bar, interrupt
        self.name = controller.name

    def start(self, slot: int, seed: int) -> None:
        self.controller.start(slot, seed)

    def act(self, slots, observations, infos):
        if self.interrupt.requested:
            raise KeyboardInterrupt
        self.bar.update(1)
        return self.controller.act(slots, observations, infos)


def tracking_summary(recording, ik_tolerance_m: float) -> dict:
    """R² of decoded against the leader's velocity, the leader's mean speed (m/s), IK misses."""
    leader = np.asarray(recording.intended, dtype=float).reshape(-1, 2)
    decoded = np.asarray(recording.decoded, dtype=float).reshape(-1, 2)
    residuals = np.array([info["ik_residual_m"] for info in recording.infos[1:]])
    moving = len(leader) > 2 and float(np.var(leader)) > 0
    return {
        "decoded_r2": r2_score(leader, decoded) if moving else None,
        "leader_speed_mean_m_s": float(np.linalg.norm(leader, axis=1).mean()) if moving else 0.0,
        "ik_not_converged": int(np.sum(residuals > ik_tolerance_m)),
    }


KEPT_INFO = (
    "intended_velocity",
    "leader_velocity",
    "cursor",
    "follower_ee",
    "follower_q",
    "leader_q",
    "ik_residual_m",
)
"""What teleop keeps of each tick's info: about 0.3 kB a tick instead of several (endless runs)."""


def run(envs, decoder, seconds: float | None, *, seed: int = 0, progress: bool = False):
    """Teleoperate for ``seconds`` (None: until Ctrl-C); the result and the episode's recording.

    ``envs``: from :func:`make_envs`; ``decoder``: a :class:`Controller` or anything
    :func:`jenkins_env.evaluation.controllers.resolve_decoder` takes; ``seed`` seeds the
    spike sampling. Ctrl-C stops the loop after the tick it is in (:class:`DeferredInterrupt`).
    The result: ``ticks``, ``interrupted``, :func:`tracking_summary` and the follower's
    ``timing`` (``TickClock.stats``, from the first tick after the reset).
    """
    from jenkins_env.evaluation.controllers import resolve_decoder
    from jenkins_env.evaluation.runner import Recording, run_wave
    from jenkins_env.evaluation.suite import Task

    config = envs.unwrapped.config
    if not isinstance(decoder, Controller):
        decoder = resolve_decoder(
            decoder, n_units=envs.unwrapped.n_units, action_limit=config.action_limit
        )
    task = Task("teleop", ENV_ID, "track", seed, 1)
    recording = Recording(task, 0, seed, info_keys=KEPT_INFO)
    options = {"path": at_centre, "duration_s": math.inf if seconds is None else seconds}
    ticks = None if seconds is None else round(seconds / BIN_S)
    bar = tqdm(total=ticks, unit="tick", disable=not progress, file=sys.stderr)
    interrupted = False
    try:
        with DeferredInterrupt() as interrupt:
            run_wave(envs, _TickBoundary(decoder, bar, interrupt), [recording], options=options)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    if recording.error is not None:
        raise JenkinsError(f"the decoder failed at step {recording.error_step}: {recording.error}")
    plant = plant_of(envs)
    result = {
        "ticks": len(recording.rewards),
        "interrupted": interrupted,
        **tracking_summary(recording, plant.ik["follower"].solver.config.tolerance_m),
        "timing": plant.timing(),
    }
    return result, recording
