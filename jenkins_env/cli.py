"""The ``jenkins`` command: a thin dispatcher to the subcommand modules.

Each subcommand lives in its own module with ``main(argv, prog) -> int`` and is imported
only when it runs, so ``jenkins data info`` does not pay for importing torch. Every
subcommand accepts ``--json`` and then prints one JSON object as the last line of stdout
(see :func:`jenkins_env.cli_output.emit`).
"""

from __future__ import annotations

import importlib
import sys

# (words, module, one-line help). The longest matching word sequence wins.
COMMANDS: tuple[tuple[tuple[str, ...], str, str], ...] = (
    (("demo",), "jenkins_env.commands.demo", "run the paper's loop headless on the shipped models"),
    (
        ("data",),
        "jenkins_env.commands.data",
        "synthesise, inspect or fetch NWB sessions (synth, info, fetch)",
    ),
    (
        ("train", "decoder"),
        "jenkins_env.commands.train_decoder",
        "train the MLP, ridge and Kalman decoders",
    ),
    (("train", "encoder"), "jenkins_env.commands.train_encoder", "train the transformer encoder"),
    (
        ("train", "ppo"),
        "jenkins_env.commands.train_ppo",
        "train a stable-baselines3 PPO agent on the env",
    ),
    (
        ("train", "refit"),
        "jenkins_env.commands.train_refit",
        "recalibrate a decoder on closed-loop data (ReFIT)",
    ),
    (
        ("eval", "decoder"),
        "jenkins_env.commands.eval_decoder",
        "score a decoder checkpoint on held-out data",
    ),
    (
        ("eval", "encoder"),
        "jenkins_env.commands.eval_encoder",
        "measure the encoder's stability and fidelity",
    ),
    (("eval", "env"), "jenkins_env.commands.eval_env", "score a decoder on the closed-loop suite"),
    (
        ("generate",),
        "jenkins_env.commands.generate",
        "write a synthetic session for a trajectory as NWB",
    ),
    (
        ("export-onnx",),
        "jenkins_env.commands.export_onnx",
        "export the streaming encoder and decoder to ONNX",
    ),
    (
        ("console",),
        "jenkins_env.commands.console",
        "serve the web console (joystick -> spikes in the browser)",
    ),
    (
        ("teleop",),
        "jenkins_env.commands.teleop",
        "leader arm -> encoder -> decoder -> follower arm at 50 Hz",
    ),
    (
        ("calibrate",),
        "jenkins_env.commands.calibrate",
        "calibrate a Koch arm and write its JSON file",
    ),
    (
        ("hw", "scan"),
        "jenkins_env.commands.hw_scan",
        "list the servo IDs and models found on a port",
    ),
    (
        ("hw", "emulate"),
        "jenkins_env.commands.hw_emulate",
        "run the Dynamixel bus emulator on a pseudo-terminal",
    ),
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
