"""``jenkins export-onnx``: the streaming encoder step and the MLP decoder as ONNX graphs.

The export and its parity checks are :func:`jenkins_env.onnx_export.export_pair`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_encoder_flag, run_command
from jenkins_env.errors import JenkinsError

ERRORS = (JenkinsError, KeyError, ValueError)
"""The errors that fail the command with exit status 1."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="onnx", help="output folder (default: ./onnx)")
    add_encoder_flag(parser, "transformer checkpoint or name")
    parser.add_argument("--decoder", default="mlp", help="MLP decoder checkpoint or name")
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins export-onnx") -> int:
    return run_command(build_parser(prog), argv, _export, ERRORS, message=str)


def _export(args) -> dict:
    from jenkins_env.onnx_export import export_pair

    return export_pair(args.encoder, args.decoder, Path(args.out))
