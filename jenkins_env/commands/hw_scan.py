"""``jenkins hw scan``: list the servo IDs and models that answer on a port."""

from __future__ import annotations

import argparse

from jenkins_env.commands.output import add_json_flag, fail
from jenkins_env.commands.shared import run_command


def build_parser(prog: str) -> argparse.ArgumentParser:
    from jenkins_env.hw.control_table import DEFAULT_BAUDRATE

    parser = argparse.ArgumentParser(prog=prog, description=__doc__)
    parser.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
    parser.add_argument("--baud", type=int, default=DEFAULT_BAUDRATE, help="bus speed (bit/s)")
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins hw scan") -> int:
    from jenkins_env.hw.bus import BusError

    return run_command(build_parser(prog), argv, _scan, (BusError, ValueError))


def _scan(args) -> dict | int:
    from jenkins_env.hw.scan import scan

    result = scan(args.port, args.baud)
    if not result["servos"]:
        return fail(
            f"no servo answered on {args.port} at {args.baud} baud: check the power and the "
            "cable, and try the factory rate with --baud 57600",
            args.json,
        )
    if args.json:
        return result
    for servo in result["servos"]:
        print(f"ID {servo['id']:>3}  {servo['model']:<12} (model number {servo['model_number']})")
    print(f"Koch arm: {result['koch_arm'] or 'not a complete Koch arm'}")
    return 0
