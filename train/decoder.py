"""Fit the MLP, ridge, Kalman and GRU decoders on one NWB session (``jenkins train decoder``).

All four see the same chronological split (``jenkins_env.data.split_session``) and fit
through the decoders' fit protocol on one episode per trial (no window or filter dynamics
cross a trial's edges): they fit on the training trials, the validation trials pick the
Kalman lag and track the MLP and the GRU per epoch, and the held-out test trials give the reported R².
``--out DIR`` receives ``DIR/mlp``, ``DIR/ridge``, ``DIR/kalman`` and ``DIR/gru``, each a checkpoint with
its model card (command, seed, data fingerprint, split, metrics, fit time).
"""

from __future__ import annotations

import platform
import time
from pathlib import Path


def train_decoders(
    session, out: Path, mlp_config, command: str, progress: bool = False, gru_config=None
) -> dict:
    """Fit, score and save the four decoders (``command`` goes in the cards); the result.

    ``gru_config``: the GRU's settings (default: ``GRUConfig(seed=mlp_config.seed)``). An MLP
    whose ``teacher`` is ``"gru"`` learns from the GRU fitted here (so the GRU fits first).
    """
    from dataclasses import replace

    import torch

    from ..checkpoint import save_checkpoint
    from ..data import default_session_path, split_session
    from ..decoders import (
        GRUConfig,
        KalmanConfig,
        RidgeConfig,
        fit_decoder,
        session_episodes,
        stack_episodes,
    )
    from ..decoders.evaluate import evaluate_decoder

    parts = split_session(session)
    train, val, test = parts["train"], parts["val"], parts["test"]
    train_episodes = stack_episodes(session_episodes(train))
    val_episodes = stack_episodes(session_episodes(val))
    gru_config = gru_config or GRUConfig(seed=mlp_config.seed, device=mlp_config.device)
    if mlp_config.teacher == "gru":
        mlp_config = replace(mlp_config, teacher=str(Path(out) / "gru"))
    configs = {
        "ridge": RidgeConfig(),
        "kalman": KalmanConfig(),
        "gru": gru_config,
        "mlp": mlp_config,
    }
    source = Path(session.source)
    training_data = {
        **session.described(),
        "embedded_default": source.resolve() == default_session_path(progress=False).resolve(),
    }
    split = {
        "rule": "chronological by trial: last 10% test, 10% before it validation, rest training",
        **{
            name: {"n_trials": part.n_trials, "n_bins": part.n_bins} for name, part in parts.items()
        },
    }
    result = {"r2": {}, "r2_xy": {}, "val_r2": {}, "fit_seconds": {}, "checkpoints": {}}
    for name, config in configs.items():
        started, started_cpu = time.perf_counter(), time.process_time()
        decoder = fit_decoder(config, train_episodes, val_episodes, progress)
        seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - started_cpu
        on_gpu = getattr(config, "device", "cpu") != "cpu"  # the networks' configs have one
        metrics = {"test": evaluate_decoder(decoder, test), "val": evaluate_decoder(decoder, val)}
        decoder.card.update(
            training_data=training_data,
            split=split,
            metrics=metrics,
            command=command,
            seed=mlp_config.seed,
            fit_seconds=round(seconds, 2),
            fit_cost=f"{seconds:.0f} s wall, {cpu_seconds:.0f} s CPU, "
            + (config.device if on_gpu else f"{torch.get_num_threads()} CPU thread(s)")
            + f", {platform.machine()}",
        )
        result["checkpoints"][name] = save_checkpoint(out / name, decoder.to_checkpoint())
        result["r2"][name] = metrics["test"]["r2"]
        result["r2_xy"][name] = metrics["test"]["r2_xy"]
        result["val_r2"][name] = metrics["val"]["r2"]
        result["fit_seconds"][name] = round(seconds, 2)
    result["checkpoint"] = result["checkpoints"]["mlp"]
    result["n_units"] = session.n_units
    result["split"] = split
    return result
