"""``jenkins train refit``: recalibrate a decoder on closed-loop data (ReFIT) and save it.

Runs :func:`jenkins_env.evaluation.refit.refit`: each round runs the decoder in closed loop on
seeds apart from the suite's scoring seeds, relabels every bin (``--labels refit``: ReFIT's
rotation toward the goal; ``true``: the user's intended velocity), refits the decoder with
its own settings on the closed-loop data so far (plus its original training data unless
``--no-original``) and scores it on the suite's own seeds. ``--out DIR`` receives the last
round's decoder as a checkpoint whose card records the rounds, episodes, labels, seeds, what
changed and every round's scores; it loads with ``--decoder DIR`` like any other.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_suite_flags, progress_wanted, run_command, suite_for


def build_parser(prog: str) -> argparse.ArgumentParser:
    from jenkins_env.evaluation.refit import LABELS, RefitSettings

    defaults = RefitSettings()
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--decoder", required=True, help="mlp | ridge | kalman | a decoder checkpoint folder"
    )
    parser.add_argument(
        "--rounds", type=int, default=defaults.rounds, help=f"default {defaults.rounds}"
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=defaults.episodes,
        help=f"closed-loop episodes per task per round (default {defaults.episodes})",
    )
    parser.add_argument("--labels", choices=LABELS, default=defaults.labels)
    parser.add_argument("--out", type=Path, required=True, help="checkpoint folder to write")
    parser.add_argument(
        "--seed", type=int, default=defaults.seed, help="picks the closed-loop seeds (0..999)"
    )
    parser.add_argument(
        "--no-original",
        action="store_true",
        help="refit on the closed-loop data alone, without the decoder's training data",
    )
    parser.add_argument(
        "--no-keep-speed",
        action="store_true",
        help="fit ReFIT labels as they are, without keeping the running decoder's speed "
        "(a least-squares refit then slows down every round)",
    )
    parser.add_argument(
        "--nwb",
        help="the session the decoder was trained on (default: the file its card names, "
        "found in the cache, else the embedded session)",
    )
    parser.add_argument(
        "--score-episodes", type=int, help="episodes per task when scoring (default: the suite's)"
    )
    add_suite_flags(parser, num_envs=16)
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins train refit") -> int:
    from jenkins_env.errors import JenkinsError

    def run(args) -> dict:
        from jenkins_env.evaluation.refit import refit

        result = refit(
            args.decoder,
            suite_for(args.suite, args.encoder),
            rounds=args.rounds,
            episodes=args.episodes,
            labels=args.labels,
            seed=args.seed,
            include_original=not args.no_original,
            keep_speed=not args.no_keep_speed,
            nwb=args.nwb,
            score_episodes=args.score_episodes,
            num_envs=args.num_envs,
            progress=progress_wanted(args.json),
        )
        # The command as typed, from prog and argv (not sys.argv, which differs when embedded).
        checkpoint = result.save(args.out, command=shlex.join([*prog.split(), *argv]))
        if not args.json:
            for score in result.rounds:
                print(
                    f"round {score.round}: success {score.success_rate:.1%}, "
                    f"ITR {score.itr_bits_per_s:.2f} bits/s, R² {score.decoded_velocity_r2:.2f}"
                )
        summary = {**result.to_dict(), "checkpoint": checkpoint}
        return summary if args.json else {k: v for k, v in summary.items() if k != "rounds"}

    errors = (JenkinsError, KeyError, OSError, ValueError)
    return run_command(build_parser(prog), argv, run, errors)
