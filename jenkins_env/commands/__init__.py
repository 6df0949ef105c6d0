"""The command-line layer: one module per ``jenkins`` subcommand, and nothing else parses arguments.

Each module has ``build_parser(prog) -> argparse.ArgumentParser`` and
``main(argv, prog) -> int``: it parses the flags, calls the library's plain functions with
typed arguments, and prints the result through :mod:`jenkins_env.commands.output` (a table,
or one JSON object as the last line of stdout with ``--json``). ``jenkins_env.cli`` maps the
command words to these modules and imports only the one that runs.
"""
