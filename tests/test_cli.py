import subprocess
import sys

from jenkins_env.cli import COMMANDS, main, resolve


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for words, _, _ in COMMANDS:
        assert " ".join(words) in out


def test_longest_command_wins():
    words, module, rest = resolve(["train", "decoder", "--epochs", "2"])
    assert words == ("train", "decoder") and module == "jenkins_env.commands.train_decoder"
    assert rest == ["--epochs", "2"]


def test_unknown_command_is_refused(capsys):
    assert main(["fly-to-the-moon"]) == 2
    assert "unknown command" in capsys.readouterr().err


def test_every_command_module_imports():
    import importlib

    for _, module, _ in COMMANDS:
        assert callable(importlib.import_module(module).main), module


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-m", "jenkins_env.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.strip()
