"""``jenkins hw emulate``: run the Dynamixel bus emulator on a pseudo-terminal."""

from __future__ import annotations

import argparse

from jenkins_env.commands.output import add_json_flag, emit


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Emulate the Koch v1.1 servo buses on pseudo-terminals; pass the printed "
        "paths as --port / --leader / --follower to the other hardware commands. To try the "
        "whole chain: `jenkins hw emulate --sweep-seconds 20 --move-leader`, then calibrate "
        "both arms with --sweep-seconds within those 20 s, then run `jenkins teleop`.",
    )
    parser.add_argument("--arm", choices=("follower", "leader", "both"), default="both")
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    parser.add_argument(
        "--sweep-seconds",
        type=float,
        default=0.0,
        help="for this long, every joint sweeps through its range (a person calibrating)",
    )
    parser.add_argument(
        "--move-leader",
        action="store_true",
        help="after the sweep, keep moving the leader slowly (a person teleoperating)",
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins hw emulate") -> int:
    args = build_parser(prog).parse_args(argv)
    from jenkins_env.hw.emulator import serve_koch

    def ready(ports: dict[str, str]) -> None:
        if args.json:
            emit({"ports": ports}, True)
        else:
            for arm, port in ports.items():
                print(f"{arm}: {port}", flush=True)
            print("Ctrl-C to stop", flush=True)

    arms = ("follower", "leader") if args.arm == "both" else (args.arm,)
    result = serve_koch(
        arms,
        seconds=args.seconds,
        sweep_s=args.sweep_seconds,
        move_leader=args.move_leader,
        on_ready=ready,
    )
    emit(result, args.json)
    return 0
