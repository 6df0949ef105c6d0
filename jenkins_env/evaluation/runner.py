"""Run a decoder through a suite's episodes on the vector env and score them.

``evaluate(decoder, suite="reach-v4")`` runs each task's episodes in waves of ``num_envs``
parallel copies of the env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``):
every wave resets its copies with the episodes' own seeds, so an episode's numbers do not
depend on ``num_envs`` or on which wave it ran in. A decoder that raises or returns an
unusable velocity fails only that episode; the report names the episode and the step.

Scoring (see :mod:`jenkins_env.evaluation.metrics`): the follower's end effector in hand
space is the cursor of the metrics (what the task's success is judged on), the target radius
is the env's ``target_window_m`` and the hold its ``hold_s``. A failed episode counts as an
unsuccessful one in ``success_rate`` and is left out of every other metric.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.evaluation import metrics
from jenkins_env.evaluation.controllers import Controller, describe_error, resolve_decoder
from jenkins_env.evaluation.nwb_export import EpisodeTrace
from jenkins_env.evaluation.report import Episode, Report
from jenkins_env.evaluation.suite import DEFAULT_SUITE, Suite, Task, check_pins, get_suite

DEFAULT_NUM_ENVS = 16
"""Parallel env copies per wave (one batched encoder call serves them all)."""

MOVING_PHASES = ("reach", "target_hold", "success")
"""Centre-out phases at or after the go cue."""


def slot_info(infos: dict, i: int) -> dict:
    """Copy ``i``'s info from a vector env's batched info dict (nested dicts included)."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        out[key] = slot_info(value, i) if isinstance(value, dict) else value[i]
    return out


@dataclass
class Recording:
    """One running episode: the per-step record the metrics and the NWB export need.

    ``info_keys``: keep only these keys of each step's info and no spike counts (a long or
    endless run, such as teleoperation, would otherwise hold several kB per step).
    """

    task: Task
    index: int
    seed: int
    info_keys: tuple[str, ...] | None = None
    counts: list = field(default_factory=list)
    intended: list = field(default_factory=list)
    decoded: list = field(default_factory=list)
    infos: list = field(default_factory=list)
    rewards: list = field(default_factory=list)
    error: str | None = None
    error_step: int | None = None
    done: bool = False

    def keep(self, info: dict) -> dict:
        """What of ``info`` this recording keeps."""
        return info if self.info_keys is None else {k: info[k] for k in self.info_keys}

    def array(self, key: str) -> np.ndarray:
        return np.array([np.asarray(info[key], dtype=float) for info in self.infos])

    def first_step(self, phases) -> int | None:
        for k, info in enumerate(self.infos):
            if info["phase"] in phases:
                return k
        return None


def _score_reach(rec: Recording, config) -> dict[str, float]:
    follower = rec.array("follower_ee")
    go = rec.first_step(MOVING_PHASES)
    go = len(follower) - 1 if go is None else go
    reach = metrics.reach_metrics(
        follower,
        rec.infos[-1]["target"],
        config.target_window_m,
        hold_steps=max(1, int(round(config.hold_s / BIN_S))),
        go_index=go,
    )
    return {**reach.to_dict(), "bits": reach.bits}


def _score_track(rec: Recording, config) -> dict[str, float]:
    start = rec.first_step(("track",))
    start = len(rec.infos) - 1 if start is None else start
    track = metrics.track_metrics(
        rec.array("follower_ee")[start:], rec.array("target")[start:], config.target_window_m
    )
    return {**track.to_dict(), "success": bool(rec.infos[-1]["is_success"])}


def score_episode(rec: Recording, config) -> Episode:
    steps = len(rec.decoded)
    if rec.error is not None:
        return Episode(rec.task.name, rec.index, rec.seed, steps, {}, rec.error, rec.error_step)
    score = _score_reach if rec.task.kind == "reach" else _score_track
    values = score(rec, config)
    values["decoded_velocity_r2"] = metrics.r2_score(rec.intended, rec.decoded)
    values["return"] = float(np.sum(rec.rewards))
    return Episode(rec.task.name, rec.index, rec.seed, steps, values)


def _summary(task: Task, episodes: list[Episode], recordings: list[Recording]) -> dict:
    clean = [e for e in episodes if not e.failed]
    if task.kind == "reach":
        fields = metrics.ReachMetrics.__dataclass_fields__
        reaches = [metrics.ReachMetrics(**{k: e.metrics[k] for k in fields}) for e in clean]
        summary = metrics.summarize_reaches(reaches)
    else:
        fields = metrics.TrackMetrics.__dataclass_fields__
        summary = metrics.summarize_tracks(
            [metrics.TrackMetrics(**{k: e.metrics[k] for k in fields}) for e in clean]
        )
    summary["success_rate"] = sum(bool(e.metrics.get("success")) for e in episodes) / len(episodes)
    ok = [r for r in recordings if r.error is None]
    summary["decoded_velocity_r2"] = (
        metrics.r2_score(
            np.concatenate([r.intended for r in ok]), np.concatenate([r.decoded for r in ok])
        )
        if ok
        else math.nan
    )
    summary["mean_return"] = (
        float(np.mean([e.metrics["return"] for e in clean])) if clean else math.nan
    )
    summary["failed_episodes"] = float(len(episodes) - len(clean))
    return dict(sorted(summary.items()))


def to_trace(rec: Recording, config, episode: Episode) -> EpisodeTrace:
    steps = len(rec.decoded)
    go = rec.first_step(MOVING_PHASES + ("track",)) or 0
    shown = rec.first_step(("delay",) + MOVING_PHASES + ("ramp", "track")) or 0
    hold = None
    if episode.metrics.get("success") and rec.task.kind == "reach":
        hold = go + int(round(episode.metrics["acquisition_time_s"] / BIN_S))

    def path(key):
        return rec.array(key)[:steps]

    return EpisodeTrace(
        task=rec.task.name,
        index=rec.index,
        seed=rec.seed,
        counts=np.array(rec.counts, dtype=np.int64).reshape(steps, -1),
        intended=np.array(rec.intended).reshape(steps, 2),
        decoded=np.array(rec.decoded).reshape(steps, 2),
        leader=path("leader_ee"),
        follower=path("follower_ee"),
        cursor=path("cursor"),
        target=path("target"),
        target_on_step=shown,
        go_step=go,
        move_step=min(go + int(round(config.reaction_time_s / BIN_S)), steps),
        acquired_step=hold,
        success=bool(episode.metrics.get("success")),
        leader_world=path("leader_ee_world"),
        follower_world=path("follower_ee_world"),
    )


def run_wave(envs, controller: Controller, recordings: list[Recording], options=None) -> None:
    """Run one wave: ``recordings`` fill the first slots; any other slot runs unrecorded.

    ``options`` go to ``envs.reset`` (e.g. ``{"path": ..., "duration_s": ...}``).
    """
    n = envs.num_envs
    seeds = [r.seed for r in recordings] + [recordings[0].seed] * (n - len(recordings))
    observations, infos = envs.reset(seed=seeds, options=options)
    for slot, rec in enumerate(recordings):
        try:
            controller.start(slot, rec.seed)
        except Exception as error:  # user code building its per-episode state
            rec.error, rec.error_step, rec.done = describe_error(error), 0, True
    step = 0
    while True:
        acting = [s for s, rec in enumerate(recordings) if not rec.done]
        if not acting:
            return
        slot_infos = [slot_info(infos, s) for s in acting]
        outputs = controller.act(acting, observations[acting], slot_infos)
        actions = np.zeros((n, 2))
        for slot, info, output in zip(acting, slot_infos, outputs, strict=True):
            rec = recordings[slot]
            if isinstance(output, BaseException):
                rec.error, rec.error_step, rec.done = describe_error(output), step, True
                continue
            actions[slot] = output
            if rec.info_keys is None:
                newest = observations[slot] if observations.ndim == 2 else observations[slot][-1]
                rec.counts.append(np.asarray(newest, dtype=np.int64))
            rec.intended.append(np.asarray(info["intended_velocity"], dtype=float))
            rec.decoded.append(output)
            rec.infos.append(rec.keep(info))
        observations, rewards, terminated, truncated, infos = envs.step(actions)
        step += 1
        for slot, rec in enumerate(recordings):
            if not rec.done and slot in acting:
                rec.rewards.append(float(rewards[slot]))
                if terminated[slot] or truncated[slot]:
                    rec.infos.append(rec.keep(slot_info(infos, slot)))
                    rec.done = True


def describe_encoder(encoder) -> str:
    """The encoder's card kind and the fingerprint of the data it was fitted on."""
    card = getattr(encoder, "card", {}) or {}
    fingerprint = (card.get("data") or {}).get("fingerprint", "")
    kind = card.get("kind", type(encoder).__name__)
    return f"{kind} (data {fingerprint[:12]})" if fingerprint else kind


def make_envs(task: Task, num_envs: int):
    """The vector env of ``task`` with ``num_envs`` copies."""
    import gymnasium as gym

    import jenkins_env.envs.registration as registration

    registration.register_envs()
    return gym.make_vec(
        task.env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **task.env_kwargs
    )


def run_suite(
    decoder,
    suite: str | Suite = DEFAULT_SUITE,
    episodes: int | None = None,
    *,
    num_envs: int = DEFAULT_NUM_ENVS,
    progress: bool = False,
) -> tuple[Report, list[EpisodeTrace], int]:
    """:func:`evaluate`, also returning every episode's trace and the encoder's unit count."""
    from tqdm import tqdm

    from jenkins_env import __version__

    suite = get_suite(suite)
    check_pins(suite)
    if episodes is not None:
        suite = suite.with_episodes(episodes)
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    controller = None
    all_episodes, summaries, traces, encoders = [], {}, [], {}
    n_units = 0
    total = sum(t.episodes for t in suite.tasks)
    with tqdm(total=total, desc="episodes", unit="ep", disable=not progress) as bar:
        for task in suite.tasks:
            envs = make_envs(task, min(num_envs, task.episodes))
            try:
                config = envs.unwrapped.config
                n_units = envs.unwrapped.n_units
                encoders[task.name] = describe_encoder(envs.unwrapped.encoder)
                if controller is None:
                    controller = (
                        decoder
                        if isinstance(decoder, Controller)
                        else resolve_decoder(
                            decoder, n_units=n_units, action_limit=config.action_limit
                        )
                    )
                recordings = [Recording(task, k, s) for k, s in enumerate(task.seeds())]
                for first in range(0, len(recordings), envs.num_envs):
                    wave = recordings[first : first + envs.num_envs]
                    run_wave(envs, controller, wave)
                    bar.update(len(wave))
            finally:
                envs.close()
            task_episodes = [score_episode(r, config) for r in recordings]
            summaries[task.name] = _summary(task, task_episodes, recordings)
            all_episodes += task_episodes
            traces += [
                to_trace(r, config, e)
                for r, e in zip(recordings, task_episodes, strict=True)
                if r.decoded
            ]
    report = Report(
        suite=suite.to_dict(),
        decoder=controller.name,
        package_version=__version__,
        summary=summaries,
        episodes=all_episodes,
        encoders=encoders,
    )
    return report, traces, n_units


def evaluate(
    decoder,
    suite: str | Suite = DEFAULT_SUITE,
    episodes: int | None = None,
    save_episodes=None,
    *,
    num_envs: int = DEFAULT_NUM_ENVS,
    progress: bool = False,
) -> Report:
    """Score ``decoder`` on ``suite`` (a name or a :class:`Suite`) and return the report.

    ``decoder``: see :func:`jenkins_env.evaluation.controllers.resolve_decoder`.
    ``episodes`` replaces every task's episode count (the report then records the change);
    ``save_episodes`` writes every episode to that NWB file
    (:func:`jenkins_env.evaluation.nwb_export.write_episodes`).
    """
    report, traces, n_units = run_suite(
        decoder, suite, episodes, num_envs=num_envs, progress=progress
    )
    if save_episodes is not None:
        from jenkins_env.evaluation.nwb_export import write_episodes

        write_episodes(
            save_episodes,
            traces,
            n_units=n_units,
            encoder=", ".join(sorted(set(report.encoders.values()))) or None,
            decoder=report.decoder,
        )
    return report
