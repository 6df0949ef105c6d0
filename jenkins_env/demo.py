"""The demo (``jenkins demo``): the loop end to end, headless, on the shipped weights.

A scripted path (centre-out reaches, a circle, a smooth random path ``random:N``, a block of
random centre-out reaches ``reaches:N`` or a CSV) is the simulated user's goal; the user's
hand is the leader arm; the encoder turns the hand's planned velocity into spikes, the
decoder (default: the shipped MLP) turns them back into velocity, and the cursor filter and
IK drive the follower. By default the user steers the follower along the path (it sees the
follower late and corrects, the leader being its correcting hand) through exact integration;
``--intention open_loop`` replays the path as it is (nobody corrects, so decoding errors
accumulate as drift), and ``--decay 0.95`` uses the paper's leaky filter (a held position
leaks back toward the centre unless the user pushes against it). Writes ``metrics.json``,
``demo.rrd`` (Rerun) and ``demo.png`` (:mod:`jenkins_env.demo_figure`) into ``--out``.

Metrics, per segment and overall: ``velocity_r2_vs_leader`` and ``velocity_gain_vs_leader``
(R² and least-squares slope of the decoded velocity on the leader's forward-kinematics
velocity, hand space); ``velocity_r2_vs_intended`` (against the encoder's input);
``follower_path_rmse_m`` (RMS distance of the follower from the scripted path, hand m), and
the same over the bins where the path moves and where it rests (``..._moving_m``,
``..._resting_m``: lag and speed show in the one, drift and jitter in the other; null for a
segment that never moves or never rests, e.g. the circle's resting);
``successes``: for centre-out (one trial per target, from a fresh reset as in the task, so
the hand starts each at the centre), the holds at a target the follower completed (``hold_s``
inside ``target_window_m`` while the path rests there, the success of the env and the
evaluation metrics); for a circle or CSV, the tracking criterion of ``JenkinsTrack-v0``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.errors import JenkinsError
from jenkins_env.jsonable import to_jsonable

MOVE_S = 0.5
HOLD_S = 1.0
"""Each scripted hold: the success hold (0.3 s) plus the loop's lag: visual delay 0.2 s, velocity
smoothing 0.1 s, the arm's servo about 0.04 s and the user's correction time 0.3 s."""
CIRCLE = {"radius_m": 0.08, "period_s": 4.0, "ramp_s": 1.0}
CIRCLE_TURNS = 2
RANDOM_PATH = {
    "duration_s": 15.0,
    "sinusoids": 5,
    "frequency_hz": (0.1, 0.8),
    "peak_speed_m_s": (0.15, 0.45),
    "extent_m": 0.10,
}
"""``random:N``: on each axis a sum of ``sinusoids`` of random frequency, amplitude (0.3-1)
and phase, eased in from the centre over 1 s, scaled to a random peak speed (natural reaching
speeds, as the fidelity issue's held-out paths) and shrunk to stay within ``extent_m``."""
RANDOM_PREFIX = "random"
CALIBRATION_REACHES = {
    "trials": 700,
    "distance_m": (0.05, 0.10),
    "move_s": (0.4, 0.7),
    "hold_s": (0.6, 1.4),
}
"""``reaches:N``: a calibration block of centre-out reaches from seed N, as a BCI is calibrated
on a block of the task it will run (Gilja et al. 2012): each trial holds at the centre, moves
(minimum jerk) to a target in a uniformly random direction, holds, returns and holds, each
distance and duration drawn uniformly from these ranges (the env's targets are 0.08 m out;
``MOVE_S`` is the demo's move)."""
REACHES_PREFIX = "reaches"


def read_csv_path(path: str | Path):
    """A :class:`SampledPath` from a CSV of ``t, x, y`` (s, hand-space m), header optional."""
    from jenkins_env.envs.task import SampledPath

    path = Path(path)
    if not path.is_file():
        raise JenkinsError(
            f"no trajectory file {path}; give center-out, circle, all, random:N, reaches:N or a "
            "CSV file"
        )
    try:
        rows = np.genfromtxt(path, delimiter=",", dtype=float)
    except ValueError as exc:
        raise JenkinsError(f"{path} is not a CSV of numbers t,x,y ({exc})") from exc
    rows = np.atleast_2d(rows)
    rows = rows[~np.all(np.isnan(rows), axis=1)]  # a header line reads as NaNs
    if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) < 2:
        raise JenkinsError(
            f"{path} must hold at least 2 rows of t,x,y (s, m); got shape {rows.shape}"
        )
    if not np.all(np.isfinite(rows)):
        raise JenkinsError(
            f"{path} has empty or non-numeric cells; every row must be t,x,y numbers"
        )
    if not np.all(np.diff(rows[:, 0]) > 0):
        raise JenkinsError(f"{path}: the times (first column) must increase strictly")
    from jenkins_env.envs.plant import cursor_limit_m

    limit = cursor_limit_m()
    if np.abs(rows[:, 1:]).max() > limit:
        raise JenkinsError(
            f"{path}: positions reach {np.abs(rows[:, 1:]).max():.3f} m; hand space spans "
            f"+-{limit:.2f} m (the env's targets are 0.08 m out). Give metres, not centimetres."
        )
    return SampledPath(rows[:, 0], rows[:, 1:])


def random_path(seed: int):
    """The smooth random path ``random:seed`` (a :class:`SampledPath`; see ``RANDOM_PATH``)."""
    from jenkins_env.envs.intention import minimum_jerk
    from jenkins_env.envs.task import SampledPath

    rng = np.random.default_rng(seed)
    spec = RANDOM_PATH
    t = np.arange(0.0, spec["duration_s"] + 1e-9, 0.01)
    n = spec["sinusoids"]
    frequency = rng.uniform(*spec["frequency_hz"], (2, n, 1))
    amplitude = rng.uniform(0.3, 1.0, (2, n, 1))
    phase = rng.uniform(0, 2 * np.pi, (2, n, 1))
    waves = (amplitude * np.sin(2 * np.pi * frequency * t + phase)).sum(axis=1).T  # (T, 2)
    points = (waves - waves[0]) * minimum_jerk(np.clip(t, 0, 1.0))[:, None]
    speed = np.linalg.norm(np.gradient(points, t, axis=0), axis=1)
    points *= rng.uniform(*spec["peak_speed_m_s"]) / speed.max()
    points *= min(1.0, spec["extent_m"] / np.abs(points).max())
    return SampledPath(t, points, lead_in_s=0.0)


def calibration_reaches(seed: int) -> list:
    """The trials of ``reaches:seed`` (:class:`WaypointPath` each; see ``CALIBRATION_REACHES``)."""
    from jenkins_env.envs.task import CENTER, WaypointPath

    rng = np.random.default_rng(seed)
    spec = CALIBRATION_REACHES
    paths = []
    for _ in range(spec["trials"]):
        angle, distance = rng.uniform(0, 2 * np.pi), rng.uniform(*spec["distance_m"])
        target = CENTER + distance * np.array([np.cos(angle), np.sin(angle)])
        moves, holds = rng.uniform(*spec["move_s"], 2), rng.uniform(*spec["hold_s"], 3)
        times = np.cumsum([0.0, holds[0], moves[0], holds[1], moves[1], holds[2]])
        points = np.array([CENTER, CENTER, target, target, CENTER, CENTER])
        paths.append(WaypointPath(times, points))
    return paths


def _seed_of(name: str, prefix: str) -> int | None:
    """``N`` of ``prefix:N`` (0 for ``prefix`` alone); ``None`` for any other name."""
    if name == prefix:
        return 0
    head, _, tail = name.partition(":")
    if head != prefix:
        return None
    if not tail.isdigit():
        raise JenkinsError(f"{name!r}: give {prefix}:N with N a non-negative integer (the seed)")
    return int(tail)


def trajectories(name: str, config) -> list[tuple[str, object, float]]:
    """``(label, path, duration_s)`` of each trajectory the demo runs: center-out, circle,
    all (both), random:N (a smooth random path from seed N), reaches:N (a calibration block
    of centre-out reaches from seed N, one trajectory a trial) or a CSV file."""
    from jenkins_env.envs.task import CenterOutTask, CirclePath, center_out_sequence

    if name in ("center-out", "circle", "all"):
        runs = []
        if name in ("center-out", "all"):
            # one trial per target, as in the task: out, hold, back, hold, from a fresh reset
            for target in CenterOutTask(config).targets:
                path = center_out_sequence(target[None], MOVE_S, HOLD_S)
                runs.append(("center-out", path, path.duration_s))
        if name in ("circle", "all"):
            path = CirclePath(phase_rad=0.0, **CIRCLE)
            runs.append(("circle", path, CIRCLE["ramp_s"] + CIRCLE_TURNS * CIRCLE["period_s"]))
        return runs
    if (seed := _seed_of(name, RANDOM_PREFIX)) is not None:
        path = random_path(seed)
        return [(f"{RANDOM_PREFIX}:{seed}", path, path.duration_s)]
    if (seed := _seed_of(name, REACHES_PREFIX)) is not None:
        label = f"{REACHES_PREFIX}:{seed}"
        return [(label, path, path.duration_s) for path in calibration_reaches(seed)]
    path = read_csv_path(name)
    return [(Path(name).stem, path, path.duration_s)]


def reach_successes(path, follower: np.ndarray, times: np.ndarray, config) -> list[bool]:
    """For each hold at a target of a centre-out sequence: did the follower complete a hold?

    Judged from the start of the move to the target to the start of the move away.
    """
    from jenkins_env.evaluation.metrics import hold_start_index, inside_target

    hold_steps = max(1, int(round(config.hold_s / BIN_S)))
    results = []
    points, stops = path.points, path.times
    for i in range(1, len(stops) - 1):
        target = points[i]
        if np.array_equal(points[i], points[i + 1]) and np.linalg.norm(target) > 0:
            during = (times >= stops[i - 1]) & (times <= stops[i + 1])
            if not during.any():  # cut off by --seconds
                continue
            inside = inside_target(follower[during], target, config.target_window_m)
            results.append(hold_start_index(inside, hold_steps) is not None)
    return results


def env_kwargs(
    encoder: str, intention: str, decay: float | None = None, smoothing_s: float | None = None
) -> dict:
    """The env settings the demo runs with (the env's defaults where ``None``)."""
    kwargs = {"encoder": encoder, "intention": intention}
    if decay is not None:
        kwargs["decay"] = decay
    if smoothing_s is not None:
        kwargs["smoothing_s"] = smoothing_s
    return kwargs


def run_segment(envs, controller, label: str, path, duration: float, seed: int) -> dict:
    """One scripted path through the evaluation runner; its per-step arrays."""
    from jenkins_env.evaluation.runner import Recording, run_wave
    from jenkins_env.evaluation.suite import Task

    task = Task(f"demo-{label}", "JenkinsReach-v0", "track", seed, 1)
    recording = Recording(task, 0, seed)
    run_wave(envs, controller, [recording], options={"path": path, "duration_s": duration})
    if recording.error is not None:
        raise JenkinsError(f"the decoder failed at step {recording.error_step}: {recording.error}")
    after = recording.infos[1:]  # what each step returned
    times = np.array([info["t"] for info in after])
    return {
        "recording": recording,
        "counts": np.array(recording.counts, dtype=float),
        "intended": np.array(recording.intended),
        "decoded": np.array(recording.decoded),
        "leader_v": np.array([info["leader_velocity"] for info in after]),
        "leader": np.array([info["leader_ee"] for info in after]),
        "follower": np.array([info["follower_ee"] for info in after]),
        "t": times,
        "path": (points := path(times)),
        "path_moving": np.any(points != path(times - BIN_S), axis=1),  # moved over the bin
        "success": bool(after[-1]["is_success"]),
    }


def velocity_scores(trace: dict) -> dict:
    from jenkins_env.evaluation.metrics import r2_score, velocity_gain

    error, moving = trace["follower"] - trace["path"], trace["path_moving"]

    return {
        "velocity_r2_vs_leader": r2_score(trace["leader_v"], trace["decoded"]),
        "velocity_gain_vs_leader": velocity_gain(trace["leader_v"], trace["decoded"]),
        "velocity_r2_vs_intended": r2_score(trace["intended"], trace["decoded"]),
        "follower_path_rmse_m": _rms(error),
        "follower_path_rmse_moving_m": _rms(error[moving]),
        "follower_path_rmse_resting_m": _rms(error[~moving]),
    }


PER_BIN_KEYS = (
    "counts",
    "intended",
    "decoded",
    "leader_v",
    "leader",
    "follower",
    "path",
    "path_moving",
)
"""The per-bin arrays of a segment's trace (one row per step)."""


def join_trials(trials: list[dict]) -> dict:
    """One segment's trials end to end, times running on from trial to trial (s)."""
    joined = {"hits": [hit for trial in trials for hit in trial["hits"]]}
    offsets = np.cumsum([0.0] + [trial["t"][-1] for trial in trials[:-1]])
    for key in PER_BIN_KEYS:
        joined[key] = np.concatenate([trial[key] for trial in trials])
    joined["t"] = np.concatenate([t["t"] + o for t, o in zip(trials, offsets, strict=True)])
    return joined


def log_to_rerun(log, trace: dict) -> None:
    """Replay one segment's recording into the Rerun log, step by step."""
    recording = trace["recording"]
    log.start_episode(recording.counts[0], recording.infos[0])
    for k, action in enumerate(recording.decoded[:-1]):
        log.log_step(recording.counts[k + 1], recording.infos[k + 1], action)
    log.end_episode()


def run_demo(
    out,
    *,
    trajectory: str = "all",
    seconds: float | None = None,
    encoder: str = "transformer",
    decoder: str = "mlp",
    seed: int = 0,
    decay: float | None = None,
    smoothing_s: float | None = None,
    intention: str = "feedback",
    repeats: int = 1,
    progress: bool = False,
) -> dict:
    """Run every path of ``trajectory`` (each capped at ``seconds``) and write the demo's files.

    ``trajectory``: center-out, circle, all (both), random:N (a smooth random path from seed
    N, see ``RANDOM_PATH``), reaches:N (see ``CALIBRATION_REACHES``) or a CSV file of
    ``t, x, y`` rows;
    ``encoder``, ``decoder``: names or folders; ``seed``: the first segment's episode seed;
    ``decay``, ``smoothing_s``: the cursor filter (default: the env's); ``intention``:
    ``feedback`` or ``open_loop``; ``repeats``: how many times to run the paths, each on
    fresh seeds (the metrics, figure and recording are the first run's; ``repeats`` in the
    result gives each metric's mean, sd and values over the runs). Writes ``metrics.json``,
    ``demo.rrd`` and ``demo.png`` into ``out``; returns the metrics.
    """
    if not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive int, got {repeats!r}")
    import gymnasium as gym
    from tqdm import tqdm

    import jenkins_env.envs.registration as registration
    from jenkins_env.demo_figure import plot_demo
    from jenkins_env.envs.rerun_logging import RerunLog
    from jenkins_env.evaluation.controllers import resolve_decoder

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    registration.register_envs()
    envs = gym.make_vec(
        "JenkinsReach-v0",
        num_envs=1,
        vectorization_mode="vector_entry_point",
        **env_kwargs(encoder, intention, decay, smoothing_s),
    )
    config = envs.unwrapped.config
    runs = trajectories(trajectory, config)
    log = RerunLog(out / "demo.rrd", application_id="jenkins_demo")
    runs_traces = [{} for _ in range(repeats)]
    try:
        controller = resolve_decoder(
            decoder, n_units=envs.unwrapped.n_units, action_limit=config.action_limit
        )
        schedule = [(r, k, run) for r in range(repeats) for k, run in enumerate(runs)]
        for r, k, (label, path, duration) in tqdm(
            schedule, desc="demo", unit="path", disable=not progress, file=sys.stderr
        ):
            episode_seed = seed + r * len(runs) + k  # every run on seeds of its own
            trace = run_segment(
                envs, controller, label, path, _capped(duration, seconds), episode_seed
            )
            if label == "center-out":
                trace["hits"] = reach_successes(path, trace["follower"], trace["t"], config)
            else:
                trace["hits"] = [trace["success"]]
            if r == 0:
                log_to_rerun(log, trace)
            runs_traces[r].setdefault(label, []).append(trace)
    finally:
        log.close()
        envs.close()
    traces = {label: join_trials(trials) for label, trials in runs_traces[0].items()}
    encoder_card = envs.unwrapped.encoder.card
    result = {
        "trajectory": trajectory,
        "encoder": encoder_card.get("kind", encoder),
        "decoder": decoder,
        "env": {key: getattr(config, key) for key in _SETTINGS},
        **score_run(traces),
    }
    if repeats > 1:
        scored = [result] + [
            score_run({label: join_trials(trials) for label, trials in run.items()})
            for run in runs_traces[1:]
        ]
        result["repeats"] = {
            "n": repeats,
            "first_seeds": [seed + r * len(runs) for r in range(repeats)],
            **spread(scored),
            "segments": {label: spread([s["segments"][label] for s in scored]) for label in traces},
        }
    figure_path = out / "demo.png"
    plot_demo(traces, config, figure_path, result)
    result["wall_s"] = time.perf_counter() - started
    result["files"] = {
        "metrics": str(out / "metrics.json"),
        "recording": str(out / "demo.rrd"),
        "figure": str(figure_path),
    }
    (out / "metrics.json").write_text(
        json.dumps(to_jsonable(result), indent=2, sort_keys=True) + "\n"
    )
    return result


_SETTINGS = ("intention", "decay", "smoothing_s", "gain", "visual_delay_s", "correction_s")


def score_run(traces: dict) -> dict:
    """The metrics of one run of the paths (``traces``: label -> joined trace), overall and per segment."""
    segments = {}
    for label, trace in traces.items():
        segments[label] = {
            "seconds": len(trace["t"]) * BIN_S,
            **velocity_scores(trace),
            **_success_scores(trace["hits"]),
        }
    every = {
        key: np.concatenate([t[key] for t in traces.values()])
        for key in ("intended", "decoded", "leader_v", "follower", "path", "path_moving", "t")
    }
    hits = [hit for trace in traces.values() for hit in trace["hits"]]
    return {
        "seconds": len(every["t"]) * BIN_S,
        **velocity_scores(every),
        **_success_scores(hits),
        "segments": segments,
    }


def _success_scores(hits: list[bool]) -> dict:
    """``success_rate`` (NaN without trials) and ``successes`` ("k/n") of a list of trial outcomes."""
    return {
        "success_rate": float(np.mean(hits)) if hits else float("nan"),
        "successes": f"{sum(hits)}/{len(hits)}",
    }


SPREAD_KEYS = (
    "velocity_r2_vs_leader",
    "velocity_gain_vs_leader",
    "follower_path_rmse_m",
    "follower_path_rmse_moving_m",
    "follower_path_rmse_resting_m",
    "success_rate",
)
"""The metrics whose spread over repeated runs ``--repeats`` reports."""


def spread(scores: list[dict]) -> dict:
    """Mean, sample sd and values of each of :data:`SPREAD_KEYS` over ``scores`` (one dict a run)."""
    out = {}
    for key in SPREAD_KEYS:
        values = np.array([s[key] for s in scores], dtype=float)
        finite = values[np.isfinite(values)]
        out[key] = {
            "mean": float(finite.mean()) if len(finite) else float("nan"),
            "sd": float(finite.std(ddof=1)) if len(finite) > 1 else float("nan"),
            "values": values.tolist(),
        }
    return out


def _capped(duration: float, seconds: float | None) -> float:
    return duration if seconds is None else min(duration, seconds)


def _rms(error: np.ndarray) -> float:
    """RMS length of the rows of ``error`` (NaN when there are none)."""
    if len(error) == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(error**2, axis=-1))))
