"""``jenkins eval env``: score a decoder on a closed-loop suite, or build the leaderboard.

Exit status 0 on success, 1 when a ``--baseline`` comparison finds a metric that got worse
(so CI fails), 2 on bad arguments. The scoring is :func:`jenkins_env.evaluation.runner.evaluate`,
:func:`jenkins_env.evaluation.gain_sweep.gain_sweep` and
:func:`jenkins_env.evaluation.leaderboard.run_leaderboard`.
"""

from __future__ import annotations

import argparse
import sys
import time

from jenkins_env.commands.output import add_json_flag, emit, fail
from jenkins_env.commands.shared import add_suite_flags, error_message, progress_wanted, suite_for


def build_parser(prog: str) -> argparse.ArgumentParser:
    from jenkins_env.evaluation.controllers import BUILTIN_DECODERS
    from jenkins_env.evaluation.runner import DEFAULT_NUM_ENVS

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Score a decoder in closed loop on a fixed, versioned evaluation suite.",
    )
    parser.add_argument(
        "--decoder",
        help=f"{' | '.join(BUILTIN_DECODERS)} | a checkpoint folder | a stable-baselines3 .zip "
        "| module:attr (an object with reset() and step(spike_counts) -> velocity, or a class)",
    )
    parser.add_argument("--episodes", type=int, help="episodes per task (default: the suite's)")
    add_suite_flags(parser, num_envs=DEFAULT_NUM_ENVS)
    parser.add_argument("--save-episodes", metavar="FILE.nwb", help="write every episode as NWB")
    parser.add_argument("--report", metavar="FILE.json", help="write the full report here")
    parser.add_argument(
        "--baseline", metavar="REPORT.json", help="list what got worse than this earlier report"
    )
    parser.add_argument(
        "--tolerance", type=float, default=0.0, help="ignore changes smaller than this"
    )
    parser.add_argument(
        "--leaderboard",
        action="store_true",
        help="score every shipped baseline and write the table and plots into --out",
    )
    parser.add_argument("--out", metavar="DIR", help="leaderboard output folder")
    parser.add_argument(
        "--gain-sweep",
        metavar="G1,G2,...",
        help="choose the decoder's output gain among these on seeds apart from the suite's, "
        "then score the suite at the chosen gain (the curve is in the result)",
    )
    parser.add_argument(
        "--gain-episodes",
        type=int,
        help="episodes per task at each gain of the sweep (default: --episodes, else the suite's)",
    )
    add_json_flag(parser)
    return parser


def _leaderboard(args) -> int:
    from jenkins_env.evaluation.leaderboard import run_leaderboard

    if not args.out:
        return fail("--leaderboard needs --out DIR", args.json, code=2)
    result = run_leaderboard(
        args.out,
        suite=suite_for(args.suite, args.encoder),
        episodes=args.episodes,
        num_envs=args.num_envs,
        progress=progress_wanted(args.json),
    )
    emit(result, args.json)
    return 0


def _gain_sweep(args):
    from jenkins_env.evaluation.gain_sweep import gain_sweep, parse_gains

    return gain_sweep(
        args.decoder,
        suite_for(args.suite, args.encoder),
        parse_gains(args.gain_sweep),
        episodes=args.episodes,
        choice_episodes=args.gain_episodes,
        save_episodes=args.save_episodes,
        num_envs=args.num_envs,
        progress=progress_wanted(args.json),
    )


def main(argv: list[str], prog: str = "jenkins eval env") -> int:
    args = build_parser(prog).parse_args(argv)
    from jenkins_env.errors import JenkinsError

    try:
        if args.leaderboard and args.gain_sweep:
            return fail("--gain-sweep scores one --decoder; leave out --leaderboard", args.json, 2)
        if args.leaderboard:
            return _leaderboard(args)
        if not args.decoder:
            return fail("give --decoder (or --leaderboard --out DIR)", args.json, code=2)
        from jenkins_env.evaluation.report import Report
        from jenkins_env.evaluation.runner import evaluate

        baseline = Report.load(args.baseline) if args.baseline else None
        started = time.perf_counter()
        sweep = _gain_sweep(args) if args.gain_sweep else None
        if sweep is None:
            report = evaluate(
                args.decoder,
                suite=suite_for(args.suite, args.encoder),
                episodes=args.episodes,
                save_episodes=args.save_episodes,
                num_envs=args.num_envs,
                progress=progress_wanted(args.json),
            )
        else:
            report = sweep.report
        elapsed = time.perf_counter() - started
    except (JenkinsError, KeyError, ValueError) as error:
        return fail(error_message(error), args.json)
    result = {
        "suite": report.suite_name,
        "decoder": report.decoder,
        **report.headline(),
        "tasks": report.summary,
        "failures": [e.describe_failure() for e in report.failures],
        "elapsed_s": elapsed,
    }
    if args.report:
        result["report"] = str(report.save(args.report))
    if args.save_episodes:
        result["episodes_nwb"] = args.save_episodes
    if sweep is not None:
        result["gain_sweep"] = sweep.to_dict()
    code = 0
    if baseline is not None:
        try:
            worse = report.compare(baseline, tolerance=args.tolerance)
        except JenkinsError as error:
            return fail(str(error), args.json)
        result["worse_than_baseline"] = [str(change) for change in worse]
        code = 1 if worse else 0
        if worse and not args.json:
            print("worse than the baseline:", *worse, sep="\n  ", file=sys.stderr)
    emit(result, args.json)
    return code
