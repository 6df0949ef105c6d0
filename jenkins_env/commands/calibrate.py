"""``jenkins calibrate``: calibrate a Koch v1.1 arm and write its JSON file."""

from __future__ import annotations

import argparse
from pathlib import Path

from jenkins_env.commands.output import add_json_flag, emit, fail
from jenkins_env.commands.shared import add_bus_flags


def build_parser(prog: str) -> argparse.ArgumentParser:
    from jenkins_env.hw.control_table import ARM_MODELS

    parser = argparse.ArgumentParser(
        prog=prog,
        description="Calibrate a Koch v1.1 arm: place it at mid-range, then sweep every joint.",
    )
    parser.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
    parser.add_argument("--arm", required=True, choices=tuple(ARM_MODELS))
    parser.add_argument("--out", type=Path, default=None, help="JSON file to write")
    add_bus_flags(parser)
    parser.add_argument(
        "--sweep-seconds",
        type=float,
        default=None,
        help="non-interactive: take mid-range at once, then sweep for this many seconds",
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins calibrate") -> int:
    args = build_parser(prog).parse_args(argv)
    from jenkins_env.hw.bus import BusError, MotorBus
    from jenkins_env.hw.calibration import (
        CalibrationError,
        ConsolePrompter,
        ScriptedPrompter,
        calibrate,
        default_calibration_path,
    )

    out = args.out or default_calibration_path(args.arm)
    prompter = ScriptedPrompter(args.sweep_seconds) if args.sweep_seconds else ConsolePrompter()
    try:
        with MotorBus.koch(
            args.port, args.arm, baudrate=args.baud, latency_ms=args.latency_ms
        ) as bus:
            calibration = calibrate(bus, args.arm, prompter)
    except (BusError, CalibrationError, ValueError) as exc:
        return fail(str(exc), args.json)
    calibration.save(out)
    emit(
        {"arm": args.arm, "port": args.port, "out": out, "joints": calibration.summary()}, args.json
    )
    return 0
