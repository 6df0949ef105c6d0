"""A stable-baselines3 PPO agent that learns to reach from the spikes alone (``jenkins train ppo``).

The agent sees the last ``--obs-window`` bins of spike counts of ``JenkinsReach-v0`` (analytic
encoder by default, for speed) and outputs the hand velocity, as a decoder would, but learns
from the env's reward instead of from recorded velocities. After training, the deterministic
policy and a random policy are scored on the same held-out episodes (seeds from 10000); the
model (``model.zip``) and a card (``card.json``: settings, command, seed, scores) go to
``--out``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

EVAL_SEED = 10_000


@dataclass(frozen=True)
class PPOSettings:
    """What one PPO run trains on, for how long, and how it is scored."""

    timesteps: int = 100_000
    out: Path = Path("runs") / "ppo"
    seed: int = 0
    encoder: str = "analytic"
    intention: str = "feedback"
    obs_window: int = 10
    n_envs: int = 4
    eval_episodes: int = 20

    def env_kwargs(self) -> dict:
        return {"encoder": self.encoder, "intention": self.intention, "obs_window": self.obs_window}


def held_out_suite(settings: PPOSettings):
    """The PPO's own held-out episodes (seeds from ``EVAL_SEED``) as an evaluation suite."""
    from ..evaluation.suite import Suite, Task

    task = Task(
        "center-out",
        "JenkinsReach-v0",
        "reach",
        EVAL_SEED,
        settings.eval_episodes,
        settings.env_kwargs(),
    )
    return Suite("ppo-heldout", "the PPO card's held-out center-out episodes", (task,))


def evaluate(policy, suite) -> dict:
    """Success, ITR and mean return of ``policy`` on ``suite``, through the evaluation runner."""
    from ..evaluation.runner import evaluate as run

    summary = run(policy, suite=suite).summary["center-out"]
    keys = ("success_rate", "itr_bits_per_s", "mean_return", "acquisition_time_s")
    return {key: summary[key] for key in keys}


def train(settings: PPOSettings, progress: bool = False) -> dict:
    """Train, score against the random policy, and write ``model.zip`` and ``card.json``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    from .. import __version__  # importing the package registers the envs
    from ..checkpoint import command_line

    torch.set_num_threads(1)
    started = time.perf_counter()
    kwargs = settings.env_kwargs()
    envs = make_vec_env(
        "JenkinsReach-v0", n_envs=settings.n_envs, seed=settings.seed, env_kwargs=kwargs
    )
    hyper = {
        "n_steps": 512,
        "batch_size": 256,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": [64, 64]},
    }
    model = PPO("MlpPolicy", envs, seed=settings.seed, verbose=0, device="cpu", **hyper)
    # learn() would otherwise configure a logger that makes an empty SB3-<date> folder in the
    # temp dir on every run; the card and the progress bar say what a run did.
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=settings.timesteps, progress_bar=progress)
    train_s = time.perf_counter() - started
    envs.close()

    suite = held_out_suite(settings)
    ppo = evaluate(model, suite)
    random = evaluate("random", suite)

    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    result = {
        "kind": "policy/ppo",
        "model": str(out / "model.zip"),
        "timesteps": settings.timesteps,
        "train_s": train_s,
        "env": {"id": "JenkinsReach-v0", **kwargs},
        "ppo": ppo,
        "random": random,
        "beats_random": ppo["mean_return"] > random["mean_return"],
    }
    card = {
        **result,
        "hyperparameters": hyper,
        "n_envs": settings.n_envs,
        "seed": settings.seed,
        "eval": {
            "episodes": settings.eval_episodes,
            "first_seed": EVAL_SEED,
            "deterministic": True,
        },
        "command": command_line(),
        "package_version": __version__,
        "load": "stable_baselines3.PPO.load(model_path); action = model.predict(obs, deterministic=True)[0]",
    }
    (out / "card.json").write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
    return result
