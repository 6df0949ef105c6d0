"""Flags and steps that more than one command shares (one definition each)."""

from __future__ import annotations

import argparse
import sys

from jenkins_env.commands.output import emit, fail


def add_encoder_flag(
    parser: argparse.ArgumentParser,
    text: str = "transformer, analytic, generator (the default session's own model) or a folder",
    default: str = "transformer",
) -> None:
    """``--encoder``: the encoder a command runs, a shipped name or a checkpoint folder."""
    parser.add_argument("--encoder", default=default, help=text)


def add_bus_flags(parser: argparse.ArgumentParser) -> None:
    """``--baud`` and ``--latency-ms`` of the commands that open a Dynamixel bus."""
    from jenkins_env.hw.bus import DEFAULT_LATENCY_MS
    from jenkins_env.hw.control_table import DEFAULT_BAUDRATE

    parser.add_argument("--baud", type=int, default=DEFAULT_BAUDRATE)
    parser.add_argument(
        "--latency-ms",
        type=float,
        default=DEFAULT_LATENCY_MS,
        help="USB adapter latency timer; replies are awaited about twice this long",
    )


def progress_wanted(as_json: bool) -> bool:
    """Progress bars only for a person at a terminal, never with ``--json``."""
    return not as_json and sys.stderr.isatty()


def error_message(error: BaseException) -> str:
    """The message of an error, a ``KeyError``'s without the quotes ``str`` adds."""
    return error.args[0] if isinstance(error, KeyError) and error.args else str(error)


def run_command(parser: argparse.ArgumentParser, argv, work, errors=(), *, message=error_message):
    """Parse ``argv`` with ``parser``, run ``work(args)`` and print what it returns.

    ``work`` returns the result (exit status 0), ``(result, exit status)``, or an exit status
    when it has reported already; an error among ``errors`` fails with exit 1, its
    ``message(error)`` on stderr (and as JSON with ``--json``).
    """
    args = parser.parse_args(argv)
    try:
        outcome = work(args)
    except errors as error:
        return fail(message(error), args.json)
    if isinstance(outcome, int):
        return outcome
    result, code = outcome if isinstance(outcome, tuple) else (outcome, 0)
    emit(result, args.json)
    return code


def add_suite_flags(parser: argparse.ArgumentParser, num_envs: int) -> None:
    """``--suite``, ``--encoder`` and ``--num-envs`` of the commands that run an evaluation suite."""
    from jenkins_env.evaluation.suite import DEFAULT_SUITE, SUITES

    parser.add_argument("--suite", default=DEFAULT_SUITE, help=f"one of {', '.join(SUITES)}")
    parser.add_argument(
        "--encoder",
        help="replace the suite's encoder (transformer | analytic | generator | a folder); the suite is renamed",
    )
    parser.add_argument("--num-envs", type=int, default=num_envs, help="parallel env copies")


def suite_for(name: str, encoder: str | None = None):
    """The evaluation suite ``name``, its encoder replaced by ``encoder`` when one is given."""
    from jenkins_env.evaluation.suite import get_suite

    suite = get_suite(name)
    return suite.with_env_kwargs(encoder=encoder) if encoder else suite
