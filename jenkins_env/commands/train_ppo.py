"""``jenkins train ppo``: a stable-baselines3 PPO agent that learns to reach from the spikes alone.

The training is :func:`jenkins_env.train.ppo.train`; its module docstring says what it writes.
"""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path

from jenkins_env.commands.output import add_json_flag
from jenkins_env.commands.shared import add_encoder_flag, progress_wanted, run_command
from jenkins_env.errors import JenkinsError
from jenkins_env.train.ppo import PPOSettings

DEFAULT = PPOSettings()


ERRORS = (JenkinsError, ValueError, FileNotFoundError)
"""The errors that fail the command with exit status 1."""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--timesteps", type=int, default=DEFAULT.timesteps, help="env steps of training"
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT.out, help=f"output folder (default: {DEFAULT.out})"
    )
    parser.add_argument(
        "--seed", type=int, default=DEFAULT.seed, help="seed of the policy and the training envs"
    )
    add_encoder_flag(parser, default=DEFAULT.encoder)
    parser.add_argument("--intention", default=DEFAULT.intention, choices=("feedback", "open_loop"))
    parser.add_argument(
        "--obs-window", type=int, default=DEFAULT.obs_window, help="bins of spikes the agent sees"
    )
    parser.add_argument("--n-envs", type=int, default=DEFAULT.n_envs, help="parallel training envs")
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=DEFAULT.eval_episodes,
        help="held-out episodes per policy",
    )
    add_json_flag(parser)
    return parser


def main(argv: list[str], prog: str = "jenkins train ppo") -> int:
    return run_command(build_parser(prog), argv, _train, ERRORS)


def _train(args) -> dict:
    for name in ("timesteps", "obs_window", "n_envs", "eval_episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1")
    from jenkins_env.train.ppo import train

    settings = PPOSettings(**{f.name: getattr(args, f.name) for f in fields(PPOSettings)})
    return train(settings, progress=progress_wanted(args.json))
