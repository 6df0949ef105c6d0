"""Closed-loop recalibration: refit a decoder on what it met in closed loop (ReFIT).

A decoder fit on recorded reaches meets, in closed loop, movements it never saw:
corrections, holds, overshoots. ReFIT (Gilja et al. 2012, Nat. Neurosci. 15:1752)
recalibrates it on closed-loop data labelled with an estimate of what the user intended.
``refit(decoder, suite="reach-v4", rounds=3, episodes=100, labels="refit")`` does that:

1. run the decoder in closed loop on ``episodes`` episodes per task of the suite, on seeds
   of their own that never overlap a scoring seed (:mod:`~jenkins_env.evaluation.calibration`;
   round ``r``, seed ``S``: ``10**9 + 10**6 S + 10**4 r + k``), through the evaluation runner;
2. relabel every bin's velocity (:func:`relabel`):

   - ``"refit"``: the decoded velocity rotated toward the goal (the target after the go cue,
     the centre before it; the path point when tracking), its speed kept, and zero while the
     cursor is on the goal (within the task's target window). The cursor is the follower's
     end effector in hand space, what success is judged on;
   - ``"true"``: ``info["intended_velocity"]``, the simulated user's own command, an upper
     bound no lab has;

3. refit the decoder with its own settings (the fit protocol of
   :mod:`jenkins_env.decoders.base`) on the closed-loop episodes of every round so far,
   together with its original training data (the training split of the session it was
   trained on, by default the embedded one of :mod:`jenkins_env.data`) unless
   ``include_original=False``;
4. score the refit decoder on the suite's own seeds; repeat for ``rounds`` rounds.

Round 0 is the decoder as given. Everything is deterministic for a fixed ``seed``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation.refit_result import RefitResult, RoundScore
from jenkins_env.evaluation.suite import DEFAULT_SUITE

LABELS = ("refit", "true")
"""How closed-loop bins are labelled (see the module docstring)."""


MIN_SPEED_RATIO = 0.1
"""Below this speed of a plain refit relative to the decoder that ran, keeping it is refused."""

_NEEDED = ("reset", "step", "fit", "predict")  # predict: the refit's speed is measured
_WHAT_REFITS = (
    "refit takes mlp, ridge, kalman, gru, a decoder checkpoint folder, or an object with reset(), "
    "step(counts), fit(episodes, validation=None, progress=False) (the fit protocol of "
    "jenkins_env.decoders.base) and predict(counts, trial_starts)"
)


@dataclass(frozen=True)
class RefitSettings:
    """What a refit run does; validated. ``episodes``: closed-loop episodes per task per round.

    ``score_episodes`` cuts every task of the scoring suite to that many episodes (default:
    the suite's own count). ``keep_speed`` (ReFIT labels only): the refit decoder keeps the
    speed of the decoder that ran (:func:`fit_keeping_speed`); ``true`` labels are fit as
    they are.
    """

    rounds: int = 3
    episodes: int = 100
    labels: str = "refit"
    seed: int = 0
    include_original: bool = True
    score_episodes: int | None = None
    keep_speed: bool = True

    def __post_init__(self):
        from jenkins_env.evaluation.calibration import MAX_ROUNDS, MAX_USER_SEED

        if self.labels not in LABELS:
            raise ValueError(f"labels must be one of {LABELS}, got {self.labels!r}")
        if not 1 <= self.rounds <= MAX_ROUNDS:
            raise ValueError(f"rounds must be in 1..{MAX_ROUNDS}, got {self.rounds}")
        if not 0 <= self.seed <= MAX_USER_SEED:
            raise ValueError(f"seed must be in 0..{MAX_USER_SEED}, got {self.seed}")
        if self.score_episodes is not None and self.score_episodes < 1:
            raise ValueError(f"score_episodes must be at least 1, got {self.score_episodes}")

    @property
    def keeps_speed(self) -> bool:
        """Whether the refits keep the running decoder's speed (ReFIT labels only)."""
        return self.keep_speed and self.labels == "refit"


def refit_velocity(decoded, position, goal, on_goal) -> np.ndarray:
    """ReFIT labels: ``decoded (T, 2)`` m/s rotated toward ``goal`` from ``position`` (T, 2) m.

    Each bin keeps its decoded speed and points from the cursor to the goal; bins where
    ``on_goal (T,)`` is true (or the cursor sits exactly on the goal) get zero velocity.
    """
    decoded = np.asarray(decoded, dtype=float)
    toward = np.asarray(goal, dtype=float) - np.asarray(position, dtype=float)
    distance = np.linalg.norm(toward, axis=1, keepdims=True)
    speed = np.linalg.norm(decoded, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        labels = np.where(distance > 0, toward / distance, 0.0) * speed
    labels[np.asarray(on_goal, dtype=bool)] = 0.0
    return labels


def relabel(infos, decoded, labels: str, target_window_m: float) -> np.ndarray:
    """The velocity label (T, 2) m/s of each closed-loop bin, by rule ``labels`` (see the module).

    ``infos[k]`` is the env's info the decoder acted on at bin ``k`` and ``decoded[k]`` its
    output; keys used: ``follower_ee``, ``goal``, ``on_target`` (refit), ``intended_velocity``
    (true). The cursor is on the goal when ``on_target`` or within ``target_window_m`` of it.
    """
    if labels not in LABELS:
        raise ValueError(f"labels must be one of {LABELS}, got {labels!r}")
    infos = list(infos)[: len(decoded)]
    if labels == "true":
        return np.array([info["intended_velocity"] for info in infos], dtype=float).reshape(-1, 2)
    position = np.array([info["follower_ee"] for info in infos], dtype=float).reshape(-1, 2)
    goal = np.array([info["goal"] for info in infos], dtype=float).reshape(-1, 2)
    on_target = np.array([bool(info["on_target"]) for info in infos])
    on_goal = on_target | (np.linalg.norm(goal - position, axis=1) <= target_window_m)
    return refit_velocity(decoded, position, goal, on_goal)


def load_refittable(decoder):
    """``decoder`` (a name, a checkpoint folder or an object) as an object that can run and refit.

    One :class:`JenkinsError` naming what is missing for anything else (e.g. ``"oracle"``, a
    policy; a decoder without ``fit``; a config that cannot ``step``).
    """
    from jenkins_env.decoders import DECODERS, load_decoder

    if isinstance(decoder, (str, Path)):
        spec = str(decoder)
        if spec in DECODERS or Path(spec).is_dir():
            return load_decoder(spec)
        raise JenkinsError(
            f"decoder {spec!r} cannot be refit: it is not a fitted decoder with reset(), step() "
            f"and fit(); {_WHAT_REFITS}"
        )
    missing = [f"{name}()" for name in _NEEDED if not callable(getattr(decoder, name, None))]
    if missing:
        name = getattr(decoder, "kind", None) or type(decoder).__name__
        raise JenkinsError(
            f"decoder {name!r} cannot be refit: it lacks {', '.join(missing)}; {_WHAT_REFITS}"
        )
    return decoder


def original_episodes(decoder, nwb=None):
    """The training split of the session ``decoder`` was trained on, as episodes, and its record.

    ``nwb``: that session's file (default: the file its card names if it is in the cache,
    where the embedded session lives, else the embedded session). ``JenkinsError`` when the
    card names a different session (by fingerprint).
    """
    from jenkins_env.data import default_session_path, read_session, split_session
    from jenkins_env.decoders import session_episodes
    from jenkins_env.resources import cache_dir

    trained_on = (getattr(decoder, "card", {}) or {}).get("training_data") or {}
    cached = cache_dir() / Path(trained_on.get("file") or "none").name
    if nwb is None:
        nwb = cached if cached.is_file() else default_session_path(progress=False)
    session = read_session(nwb)
    expected = trained_on.get("fingerprint")
    if expected and expected != session.fingerprint:
        raise JenkinsError(
            f"the decoder was trained on {trained_on.get('file', 'another session')} "
            f"(fingerprint {expected[:12]}...), not {Path(session.source).name} "
            f"({session.fingerprint[:12]}...); give that session (--nwb FILE) or refit on the "
            "closed-loop data alone (--no-original)"
        )
    train = split_session(session)["train"]
    record = {
        "file": Path(session.source).name,
        "fingerprint": session.fingerprint,
        "split": "train",
        "n_trials": train.n_trials,
        "n_bins": train.n_bins,
    }
    return session_episodes(train), record


def collect(decoder, suite, labels: str, num_envs: int):
    """Run ``decoder`` on every episode of ``suite``: the relabelled episodes, the same episodes
    with the decoded velocity as labels, and a summary (first seed of each task, episodes,
    bins, their success rate)."""
    from jenkins_env.decoders import Episode
    from jenkins_env.evaluation.controllers import resolve_decoder
    from jenkins_env.evaluation.runner import Recording, make_envs, run_wave

    episodes, decoded, successes, first_seeds = [], [], 0, {}
    for task in suite.tasks:
        envs = make_envs(task, min(num_envs, task.episodes))
        try:
            env = envs.unwrapped
            if decoder.n_units != env.n_units:
                raise JenkinsError(
                    f"the decoder reads {decoder.n_units} units but task {task.name!r}'s "
                    f"encoder gives {env.n_units}; refit on an env with the decoder's units"
                )
            controller = resolve_decoder(decoder, action_limit=env.config.action_limit)
            recordings = [Recording(task, k, s) for k, s in enumerate(task.seeds())]
            for first in range(0, len(recordings), envs.num_envs):
                run_wave(envs, controller, recordings[first : first + envs.num_envs])
            window_m = env.config.target_window_m
        finally:
            envs.close()
        first_seeds[task.name] = task.seed
        for rec in recordings:
            if rec.error is not None or not rec.decoded:
                continue
            successes += bool(rec.infos[-1]["is_success"])
            counts = np.array(rec.counts)
            episodes.append(Episode(counts, relabel(rec.infos, rec.decoded, labels, window_m)))
            decoded.append(Episode(counts, np.array(rec.decoded)))
    total = sum(task.episodes for task in suite.tasks)
    summary = {
        "first_seeds": first_seeds,
        "episodes": total,
        "bins": int(sum(e.n_bins for e in episodes)),
        "success_rate": successes / total,
    }
    return episodes, decoded, summary


def fit_keeping_speed(base, training, ran, labelled=None):
    """``base`` refit on ``training`` episodes at the speed of the decoder that ran.

    ReFIT labels keep each bin's decoded speed, but a least-squares fit on them shrinks its
    outputs toward zero (by about its R² on them), so without this every round is slower than
    the last (ridge, 3 rounds: ITR -10%). ``ran``: episodes of this round's counts labelled
    with what the running decoder decoded; ``labelled``: the same episodes with their ReFIT
    labels. This fits once, measures the slope ``r`` of the new outputs on the running
    decoder's (:func:`jenkins_env.evaluation.metrics.velocity_gain`) over the bins whose
    label moves (off the goal, where ReFIT keeps the speed; every bin when ``labelled`` is
    None or none moves), and fits again on every label divided by ``r``: for the shipped
    decoders, whose fits scale with their labels, that is the first fit with its output
    scaled by ``1 / r``. On the goal the labels are zero by design (the centre before the go
    cue, the hold: about 40% of a reach's bins), so a refit that slows there follows its
    labels; counted as shrinkage, it sped every reach up (the one-network MLP, 3 rounds on reach-v2:
    9% faster than it ran, past its best gain, ITR -14%; counted off the goal, 2% and -8%).
    Returns the decoder and ``r``.
    """
    from jenkins_env.decoders import Episode, fit_decoder, stack_episodes
    from jenkins_env.evaluation.metrics import velocity_gain

    first = fit_decoder(base, training)
    ran = stack_episodes(ran)
    moving = np.ones(len(ran.velocity), dtype=bool)
    if labelled is not None:
        moving = np.linalg.norm(stack_episodes(labelled).velocity, axis=1) > 0
        if not moving.any():
            moving[:] = True
    predicted = first.predict(ran.counts, ran.starts)
    ratio = velocity_gain(ran.velocity[moving], predicted[moving])
    if not ratio > MIN_SPEED_RATIO:
        raise JenkinsError(
            f"the refit decoder moves at {ratio:.3g} times the speed of the decoder that ran; "
            f"below {MIN_SPEED_RATIO} its speed cannot be kept (refit with keep_speed=False, "
            "or collect more closed-loop episodes)"
        )
    scaled = [Episode(e.counts, e.velocity / ratio) for e in training]
    return fit_decoder(base, scaled), ratio


def _score(decoder, suite, settings: RefitSettings, num_envs: int) -> dict:
    from jenkins_env.evaluation.runner import evaluate

    report = evaluate(decoder, suite, episodes=settings.score_episodes, num_envs=num_envs)
    return report.headline()


def refit(
    decoder,
    suite=DEFAULT_SUITE,
    rounds: int = 3,
    episodes: int = 100,
    labels: str = "refit",
    seed: int = 0,
    include_original: bool = True,
    *,
    nwb=None,
    score_episodes: int | None = None,
    keep_speed: bool = True,
    num_envs: int = 16,
    progress: bool = False,
) -> RefitResult:
    """Recalibrate ``decoder`` in closed loop on ``suite`` (see the module docstring).

    ``decoder``: ``"mlp" | "ridge" | "kalman"``, a checkpoint folder, or a fitted decoder
    object (:func:`load_refittable`). ``nwb``: the session the decoder was trained on, when
    not the embedded one. Returns the refit decoder and every round's scores.
    """
    from tqdm import tqdm

    from jenkins_env.decoders import fit_decoder
    from jenkins_env.evaluation.calibration import refit_suite
    from jenkins_env.evaluation.suite import check_pins, get_suite

    settings = RefitSettings(
        rounds, episodes, labels, seed, include_original, score_episodes, keep_speed
    )
    base_name = decoder if isinstance(decoder, (str, Path)) else type(decoder).__name__
    base = load_refittable(decoder)
    suite = get_suite(suite)
    check_pins(suite)
    plans = [refit_suite(suite, seed, r, episodes) for r in range(1, rounds + 1)]
    original, original_record = [], None
    if include_original:
        original, original_record = original_episodes(base, nwb)
    result = RefitResult(
        decoder=base,
        base=str(base_name),
        base_decoder=base,
        suite=suite.name,
        settings=settings,
        original_data=original_record,
    )
    closed_loop = []
    with tqdm(total=1 + 3 * rounds, desc="refit", unit="stage", disable=not progress) as bar:
        bar.set_postfix_str("round 0: scoring")
        result.rounds.append(RoundScore(0, **_score(base, suite, settings, num_envs)))
        bar.update()
        current = base
        for r, plan in enumerate(plans, start=1):
            bar.set_postfix_str(f"round {r}: closed loop")
            new_episodes, ran, collected = collect(current, plan, labels, num_envs)
            closed_loop += new_episodes
            bar.update()
            bar.set_postfix_str(f"round {r}: fitting")
            training = closed_loop + original
            started = time.perf_counter()
            if settings.keeps_speed:
                current, speed_ratio = fit_keeping_speed(base, training, ran, new_episodes)
            else:
                current, speed_ratio = fit_decoder(base, training), None
            fit_s = round(time.perf_counter() - started, 2)
            bar.update()
            bar.set_postfix_str(f"round {r}: scoring")
            score = _score(current, suite, settings, num_envs)
            result.rounds.append(
                RoundScore(
                    r,
                    **score,
                    collected=collected,
                    training_bins=int(sum(e.n_bins for e in training)),
                    speed_ratio=speed_ratio,
                    fit_s=fit_s,
                )
            )
            bar.update()
    result.decoder = current
    return result
