"""Output shared by every subcommand: a human table, or one JSON object as the last line."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from jenkins_env.jsonable import to_jsonable


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object as the last line"
    )


def format_table(result: dict[str, Any], indent: int = 0) -> str:
    lines = []
    for key, value in result.items():
        pad = " " * indent
        if isinstance(value, dict):
            lines.append(f"{pad}{key}:")
            lines.append(format_table(value, indent + 2))
        elif isinstance(value, float):
            lines.append(f"{pad}{key:<28} {value:.4g}")
        else:
            lines.append(f"{pad}{key:<28} {value}")
    return "\n".join(lines)


def emit(result: dict[str, Any], as_json: bool, stream=None) -> None:
    """Print ``result`` as a table, or as one JSON line when ``as_json``."""
    stream = stream or sys.stdout
    if as_json:
        print(json.dumps(to_jsonable(result), sort_keys=True), file=stream, flush=True)
    else:
        print(format_table(to_jsonable(result)), file=stream, flush=True)


def fail(message: str, as_json: bool, code: int = 1) -> int:
    """Report an error: stderr for people, ``{"error": ...}`` on stdout for scripts."""
    print(f"error: {message}", file=sys.stderr)
    if as_json:
        print(json.dumps({"error": message}), flush=True)
    return code
