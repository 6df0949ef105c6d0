"""The ``jenkins`` command: the dispatch table from command words to :mod:`jenkins_env.commands`.

Each subcommand is one module of ``jenkins_env.commands`` with ``build_parser(prog)`` and
``main(argv, prog) -> int``; it is imported only when it runs, so ``jenkins data info`` does
not pay for importing torch. Every subcommand accepts ``--json`` and then prints one JSON
object as the last line of stdout (see :func:`jenkins_env.commands.output.emit`).
"""

from __future__ import annotations

import importlib
import sys

HELP: tuple[tuple[str, str], ...] = (
    ("demo", "run the paper's loop headless on the shipped models"),
    ("data", "synthesise, inspect or fetch NWB sessions (synth, info, fetch)"),
    ("train decoder", "train the MLP, ridge, Kalman and GRU decoders"),
    ("train encoder", "train the transformer encoder"),
    ("train ppo", "train a stable-baselines3 PPO agent on the env"),
    ("train refit", "recalibrate a decoder on closed-loop data (ReFIT)"),
    ("eval decoder", "score a decoder checkpoint on held-out data"),
    ("eval encoder", "measure the encoder's stability and fidelity"),
    ("eval env", "score a decoder on the closed-loop suite"),
    ("generate", "write a synthetic session for a trajectory as NWB"),
    ("export-onnx", "export the streaming encoder and decoder to ONNX"),
    ("console", "serve the web console (joystick -> spikes in the browser)"),
    ("teleop", "leader arm -> encoder -> decoder -> follower arm at 50 Hz"),
    ("calibrate", "calibrate a Koch arm and write its JSON file"),
    ("hw scan", "list the servo IDs and models found on a port"),
    ("hw emulate", "run the Dynamixel bus emulator on a pseudo-terminal"),
)
"""Every command, as typed, and its one-line help."""


def _module(words: str) -> str:
    """The commands module of ``words``: ``train decoder`` -> ``jenkins_env.commands.train_decoder``."""
    return "jenkins_env.commands." + words.replace(" ", "_").replace("-", "_")


# (words, module, one-line help). The longest matching word sequence wins.
COMMANDS: tuple[tuple[tuple[str, ...], str, str], ...] = tuple(
    (tuple(words.split()), _module(words), text) for words, text in HELP
)


def usage() -> str:
    lines = ["usage: jenkins COMMAND [ARGS] [--json]", "", "commands:"]
    for words, _, help_text in COMMANDS:
        lines.append(f"  {' '.join(words):<16} {help_text}")
    lines.append("")
    lines.append("Run `jenkins COMMAND --help` for a command's options.")
    return "\n".join(lines)


def resolve(argv: list[str]) -> tuple[tuple[str, ...], str, list[str]] | None:
    """The matching command's words, its module, and the remaining arguments."""
    best = None
    for words, module, _ in COMMANDS:
        if tuple(argv[: len(words)]) == words and (best is None or len(words) > len(best[0])):
            best = (words, module, argv[len(words) :])
    return best


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        from jenkins_env import __version__

        print(__version__)
        return 0
    found = resolve(argv)
    if found is None:
        print(f"jenkins: unknown command {' '.join(argv[:2])!r}\n\n{usage()}", file=sys.stderr)
        return 2
    words, module_name, rest = found
    module = importlib.import_module(module_name)
    return int(module.main(rest, prog="jenkins " + " ".join(words)) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
