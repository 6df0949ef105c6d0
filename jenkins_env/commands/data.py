"""``jenkins data synth | info | fetch``: write, inspect or download NWB sessions.

The work is :func:`jenkins_env.data.synthesize_session`,
:func:`jenkins_env.data.summary.summarize_session` and
:func:`jenkins_env.data.fetch.fetch_sessions`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import run_command


def build_parser(prog: str) -> argparse.ArgumentParser:
    from jenkins_env.data.fetch import DANDISET, JENKINS_SESSIONS, PAPER_SESSION
    from jenkins_env.data.stats import EPOCHS

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)

    synth = commands.add_parser("synth", help="write a synthetic Jenkins-like session as NWB")
    synth.add_argument("--out", required=True, type=Path, help="output .nwb file")
    synth.add_argument("--trials", type=int, default=1000, help="number of trials (default 1000)")
    synth.add_argument("--units", type=int, default=192, help="number of units (default 192)")
    synth.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    add_json_flag(synth)

    info = commands.add_parser("info", help="summarise an NWB session and its statistics")
    info.add_argument(
        "path", type=Path, help="an NWB file in the DANDI 000070 layout (or an NLB MC_Maze one)"
    )
    info.add_argument(
        "--epoch",
        choices=sorted(EPOCHS),
        help="statistics over a window around movement onset only (move: -250..+450 ms, "
        "trials with a movement onset), next to the real Jenkins figures of that window",
    )
    info.add_argument(
        "--decodability",
        action="store_true",
        help="also fit the project's ridge on the training split and report its held-out R² "
        "per movement kind, next to a Wiener filter's on real Jenkins (takes a minute or two)",
    )
    add_json_flag(info)

    fetch = commands.add_parser("fetch", help=f"download Jenkins sessions of DANDI {DANDISET}")
    fetch.add_argument(
        "--session",
        action="append",
        choices=JENKINS_SESSIONS,
        help=f"session date (repeatable; default {PAPER_SESSION}, the one the paper used)",
    )
    fetch.add_argument("--all", action="store_true", help="all four Jenkins sessions")
    fetch.add_argument("--out", type=Path, default=None, help="folder (default: the cache)")
    add_json_flag(fetch)
    return parser


def main(argv: list[str], prog: str = "jenkins data") -> int:
    from jenkins_env.errors import DataError

    def run(args) -> dict:
        return {"synth": synth, "info": info, "fetch": fetch}[args.command](args)

    return run_command(build_parser(prog), argv, run, (DataError, ValueError))


def synth(args) -> dict:
    from jenkins_env.data import synthesize_session

    started = time.perf_counter()
    path = synthesize_session(
        args.out, n_trials=args.trials, n_units=args.units, seed=args.seed, progress=not args.json
    )
    return {
        "path": path,
        "n_trials": args.trials,
        "n_units": args.units,
        "seed": args.seed,
        "size_mb": path.stat().st_size / 1e6,
        "seconds": time.perf_counter() - started,
    }


def info(args) -> dict:
    from jenkins_env.data.summary import summarize_session

    return summarize_session(args.path, epoch=args.epoch, decodability=args.decodability)


def fetch(args) -> dict:
    from jenkins_env.data.fetch import JENKINS_SESSIONS, PAPER_SESSION, fetch_sessions

    sessions = list(JENKINS_SESSIONS) if args.all else (args.session or [PAPER_SESSION])
    return fetch_sessions(sessions, args.out)
