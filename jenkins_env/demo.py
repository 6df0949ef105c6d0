"""``jenkins demo``: the paper's loop end to end, headless, on the shipped weights.

The leader arm moves through centre-out reaches and a circle (or a CSV path); the encoder
turns its planned velocity into spikes, the shipped MLP decoder turns the spikes back into
velocity, and the decay filter and IK drive the follower. The env runs with the open-loop
intention (the paper's leader-to-follower replay). Writes ``metrics.json``, ``demo.rrd``
(Rerun) and ``demo.png`` into ``--out``.

Metrics: ``velocity_r2_vs_leader`` is the R² of the decoded velocity against the leader's
velocity (forward kinematics, hand space); ``velocity_r2_vs_intended`` against the intended
velocity the encoder was given, the decoder's proper target. They differ by the decay filter's
leak compensation, ``(1 - decay) / dt`` times the position (see ``JenkinsReach-v0``), and are
equal with ``--decay 1``;
``tracking_rmse_m`` is the RMS distance between the follower's and the leader's end
effectors in reach-plane metres; ``success_rate`` is the share of centre-out reaches whose
follower got within ``target_window_m`` of the target during the hold there (for a circle or
a CSV path: whether the follower was on target for ``track_success_fraction`` of the time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from jenkins_env.cli_output import add_json_flag, emit, fail
from jenkins_env.constants import BIN_S, DEFAULT_DECAY
from jenkins_env.errors import JenkinsError

MOVE_S = 0.5
HOLD_S = 0.3
CIRCLE = {"radius_m": 0.08, "period_s": 4.0, "ramp_s": 1.0}
CIRCLE_TURNS = 2


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    parser.add_argument(
        "--trajectory",
        default="all",
        help="center-out, circle, all (both, the default) or a CSV file of t,x,y rows (s, hand m)",
    )
    parser.add_argument(
        "--seconds", type=float, help="cap on each trajectory's duration (s; default: all of it)"
    )
    parser.add_argument(
        "--encoder", default="transformer", help="transformer, analytic or a folder"
    )
    parser.add_argument("--decoder", default="mlp", help="mlp, ridge, kalman or a folder")
    parser.add_argument("--seed", type=int, default=0, help="seed of the spike sampling")
    parser.add_argument(
        "--decay",
        type=float,
        default=DEFAULT_DECAY,
        help="decay filter lambda (default: the paper's 0.95)",
    )
    parser.add_argument(
        "--intention",
        default="open_loop",
        choices=("open_loop", "feedback"),
        help="open_loop: the paper's replay (default); feedback: the user corrects what it sees",
    )
    add_json_flag(parser)
    return parser


def read_csv_path(path: str | Path):
    """A :class:`SampledPath` from a CSV of ``t, x, y`` (s, hand-space m), header optional."""
    from jenkins_env.envs.task import SampledPath

    path = Path(path)
    if not path.is_file():
        raise JenkinsError(f"no trajectory file {path}; give center-out, circle, all or a CSV file")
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
    if np.abs(rows[:, 1:]).max() > 0.16:
        raise JenkinsError(
            f"{path}: positions reach {np.abs(rows[:, 1:]).max():.3f} m; hand space spans "
            "+-0.16 m (targets at 0.12 m). Give metres, not centimetres."
        )
    return SampledPath(rows[:, 0], rows[:, 1:])


def trajectories(name: str, config) -> list[tuple[str, object, float]]:
    """``(label, path, duration_s)`` of each trajectory the demo runs."""
    from jenkins_env.envs.task import CenterOutTask, CirclePath, center_out_sequence

    if name in ("center-out", "circle", "all"):
        runs = []
        if name in ("center-out", "all"):
            targets = CenterOutTask(config).targets
            path = center_out_sequence(targets, MOVE_S, HOLD_S)
            runs.append(("center-out", path, path.duration_s))
        if name in ("circle", "all"):
            path = CirclePath(phase_rad=0.0, **CIRCLE)
            runs.append(("circle", path, CIRCLE["ramp_s"] + CIRCLE_TURNS * CIRCLE["period_s"]))
        return runs
    path = read_csv_path(name)
    return [(Path(name).stem, path, path.duration_s)]


def reach_success(path, follower: np.ndarray, times: np.ndarray, window_m: float) -> list[bool]:
    """For each hold at a target of a centre-out sequence: did the follower get within ``window_m``?"""
    results = []
    points, stops = path.points, path.times
    for i in range(len(stops) - 1):
        target = points[i]
        if np.array_equal(points[i], points[i + 1]) and np.linalg.norm(target) > 0:
            during = (times >= stops[i]) & (times <= stops[i + 1])
            if during.any():
                distance = np.linalg.norm(follower[during] - target, axis=1)
                results.append(bool(distance.min() <= window_m))
    return results


def run_demo(args, progress: bool) -> dict:
    from tqdm import tqdm

    from jenkins_env.envs.reach import JenkinsReachEnv
    from jenkins_env.envs.rerun_logging import RerunRecorder
    from jenkins_env.metrics import r2_score
    from jenkins_env.policies import DecoderPolicy
    from jenkins_env.reach_plane import HAND_TO_ROBOT

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    env = JenkinsReachEnv(encoder=args.encoder, intention=args.intention, decay=args.decay)
    runs = trajectories(args.trajectory, env.config)
    policy = DecoderPolicy.load(args.decoder, env.config.action_limit, n_units=env.n_units)
    recorder = RerunRecorder(env, path=out / "demo.rrd", application_id="jenkins_demo")
    segments, traces = {}, {}
    total_steps = sum(int(round(_capped(d, args.seconds) / BIN_S)) for _, _, d in runs)
    bar = tqdm(total=total_steps, desc="demo", unit="step", disable=not progress, file=sys.stderr)
    try:
        for k, (label, path, duration) in enumerate(runs):
            duration = _capped(duration, args.seconds)
            options = {"path": path, "duration_s": duration}
            observation, info = recorder.reset(seed=args.seed if k == 0 else None, options=options)
            policy.reset()
            trace = {
                key: []
                for key in ("counts", "intended", "decoded", "leader_v", "leader", "follower", "t")
            }
            while True:
                action = policy.act(observation, info)
                trace["counts"].append(observation)
                trace["intended"].append(info["intended_velocity"])
                trace["decoded"].append(action)
                observation, _, terminated, truncated, info = recorder.step(action)
                trace["leader_v"].append(info["leader_velocity"])
                trace["leader"].append(info["leader_ee"])
                trace["follower"].append(info["follower_ee"])
                trace["t"].append(info["t"])
                bar.update()
                if terminated or truncated:
                    break
            trace = {key: np.array(value) for key, value in trace.items()}
            if label == "center-out":
                hits = reach_success(
                    path, trace["follower"], trace["t"], env.config.target_window_m
                )
            else:
                hits = [bool(info["is_success"])]
            traces[label] = trace
            segments[label] = {
                "seconds": len(trace["t"]) * BIN_S,
                "velocity_r2_vs_leader": r2_score(trace["leader_v"], trace["decoded"]),
                "velocity_r2_vs_intended": r2_score(trace["intended"], trace["decoded"]),
                "tracking_rmse_m": HAND_TO_ROBOT * _rms(trace["follower"] - trace["leader"]),
                "success_rate": float(np.mean(hits)) if hits else float("nan"),
                "successes": f"{sum(hits)}/{len(hits)}",
            }
    finally:
        bar.close()
        recorder.close()
    every = {
        key: np.concatenate([t[key] for t in traces.values()])
        for key in next(iter(traces.values()))
    }
    hits_total = sum(int(s["successes"].split("/")[0]) for s in segments.values())
    count_total = sum(int(s["successes"].split("/")[1]) for s in segments.values())
    result = {
        "trajectory": args.trajectory,
        "encoder": env.encoder.card.get("kind", args.encoder),
        "decoder": args.decoder,
        "seconds": len(every["t"]) * BIN_S,
        "velocity_r2_vs_leader": r2_score(every["leader_v"], every["decoded"]),
        "velocity_r2_vs_intended": r2_score(every["intended"], every["decoded"]),
        "tracking_rmse_m": HAND_TO_ROBOT * _rms(every["follower"] - every["leader"]),
        "success_rate": hits_total / count_total if count_total else float("nan"),
        "segments": segments,
    }
    figure_path = out / "demo.png"
    plot_demo(traces, env.config, figure_path, result)
    result["wall_s"] = time.perf_counter() - started
    result["files"] = {
        "metrics": str(out / "metrics.json"),
        "recording": str(out / "demo.rrd"),
        "figure": str(figure_path),
    }
    from jenkins_env.cli_output import to_jsonable

    (out / "metrics.json").write_text(
        json.dumps(to_jsonable(result), indent=2, sort_keys=True) + "\n"
    )
    return result


def plot_demo(traces: dict, config, path: Path, result: dict) -> None:
    """Raster, leader vs decoded velocity, and leader vs follower paths, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    labels = list(traces)
    t_offsets = np.cumsum([0.0] + [len(traces[k]["t"]) * BIN_S for k in labels])
    counts = np.concatenate([traces[k]["counts"] for k in labels])
    counts = counts[:, -1] if counts.ndim == 3 else counts
    t = np.concatenate(
        [traces[k]["t"] - BIN_S + t0 for k, t0 in zip(labels, t_offsets, strict=False)]
    )
    fig = plt.figure(figsize=(13, 11), constrained_layout=True)
    grid = fig.add_gridspec(4, max(2, len(labels)), height_ratios=[1.2, 0.8, 0.8, 1.8])
    raster = fig.add_subplot(grid[0, :])
    raster.imshow(
        np.minimum(counts.T, 3),
        aspect="auto",
        cmap="Greys",
        interpolation="nearest",
        extent=(t[0], t[-1] + BIN_S, counts.shape[1], 0),
    )
    raster.set_ylabel("unit")
    raster.set_title(f"synthetic spikes ({result['encoder']}, {counts.shape[1]} units, 20 ms bins)")
    for axis_index, name in enumerate("xy"):
        ax = fig.add_subplot(grid[1 + axis_index, :], sharex=raster)
        for key, style in (
            ("leader_v", {"color": "#1f77b4", "lw": 1.6, "label": "leader (FK)"}),
            (
                "intended",
                {"color": "#2ca02c", "lw": 1.0, "ls": "--", "label": "intended (encoder input)"},
            ),
            (
                "decoded",
                {
                    "color": "#d62728",
                    "lw": 0.8,
                    "alpha": 0.8,
                    "label": f"decoded ({result['decoder']})",
                },
            ),
        ):
            ax.plot(t, np.concatenate([traces[k][key][:, axis_index] for k in labels]), **style)
        ax.set_ylabel(f"v{name} (hand m/s)")
        for t0 in t_offsets[1:-1]:
            ax.axvline(t0, color="0.5", lw=0.8)
        if axis_index == 0:
            ax.legend(loc="upper right", ncol=3, fontsize=8)
            ax.set_title(
                f"hand velocity: R² decoded vs intended {result['velocity_r2_vs_intended']:.2f}, "
                f"vs leader {result['velocity_r2_vs_leader']:.2f}"
            )
        else:
            ax.set_xlabel("time (s)")
    for i, label in enumerate(labels):
        ax = fig.add_subplot(grid[3, i])
        trace = traces[label]
        ax.plot(*trace["leader"].T, color="#1f77b4", lw=1.6, label="leader")
        ax.plot(*trace["follower"].T, color="#d62728", lw=1.0, label="follower")
        if label == "center-out":
            from jenkins_env.envs.task import CenterOutTask

            for target in CenterOutTask(config).targets:
                ax.add_patch(Circle(target, config.target_window_m, color="#2ca02c", alpha=0.25))
        segment = result["segments"][label]
        ax.set_title(
            f"{label}: RMSE {100 * segment['tracking_rmse_m']:.1f} cm (robot), "
            f"success {segment['successes']}"
        )
        ax.set_aspect("equal")
        ax.set_xlim(-0.16, 0.16)
        ax.set_ylim(-0.16, 0.16)
        ax.set_xlabel("hand x (m)")
        ax.set_ylabel("hand y (m)")
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "jenkins demo: leader -> encoder -> spikes -> decoder -> decay filter -> IK -> follower"
    )
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _capped(duration: float, seconds: float | None) -> float:
    return duration if seconds is None else min(duration, seconds)


def _rms(error: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(error**2, axis=-1))))


def main(argv: list[str], prog: str = "jenkins demo") -> int:
    args = build_parser(prog).parse_args(argv)
    if args.seconds is not None and not args.seconds > 0:
        return fail(f"--seconds must be positive, got {args.seconds}", args.json)
    try:
        result = run_demo(args, progress=not args.json and sys.stderr.isatty())
    except (JenkinsError, ValueError, FileNotFoundError) as exc:
        return fail(str(exc), args.json)
    emit(result, args.json)
    return 0
