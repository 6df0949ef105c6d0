"""``jenkins console``: serve the web console (joystick -> spikes in the browser).

The server is :class:`jenkins_env.console.server.ConsoleServer`.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from jenkins_env.commands.output import add_json_flag, emit, fail


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Serve the web console: a joystick drives the exported encoder in your browser.",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default: loopback)")
    parser.add_argument("--port", type=int, default=8050, help="port (0 picks a free one)")
    parser.add_argument(
        "--models",
        type=Path,
        default=None,
        help="folder from `jenkins export-onnx` (default: shipped)",
    )
    add_json_flag(parser)
    return parser


def _stop_on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str], prog: str = "jenkins console") -> int:
    args = build_parser(prog).parse_args(argv)
    from jenkins_env.console.server import ConsoleServer, default_models_dir, install_command

    models_dir = args.models if args.models is not None else default_models_dir()
    if not models_dir.is_dir():
        return fail(
            f"models folder {models_dir} does not exist; write one with "
            "`jenkins export-onnx --out DIR` and pass --models DIR",
            args.json,
        )
    try:
        server = ConsoleServer((args.host, args.port), models_dir)
    except OSError as exc:
        return fail(
            f"cannot listen on {args.host}:{args.port} ({exc}); pass another --port", args.json
        )

    status = server.status()
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"warning: listening on {args.host}: other machines can load the console",
            file=sys.stderr,
        )
    if not status["ort_installed"]:
        print(
            f"warning: onnxruntime-web is missing from {server.ort_dir}; run `{install_command()}`",
            file=sys.stderr,
        )
    if status["missing_models"]:
        print(f"warning: {models_dir} lacks {', '.join(status['missing_models'])}", file=sys.stderr)
    print(f"jenkins console: open {server.url} (Ctrl-C stops)", file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    emit({"url": server.url, "requests_served": server.requests_served, **status}, args.json)
    return 0
