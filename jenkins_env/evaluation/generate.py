"""Synthetic spiking for a trajectory, written as an NWB session (``jenkins generate``).

Each trajectory (``center-out``: out to every target and back; ``circle``; ``all``: both;
``random:N``; ``reaches:N``, a calibration block of centre-out reaches, one trial each; or a CSV
of ``t, x, y`` rows in s and hand-space metres, as ``jenkins demo`` takes) is replayed
by the leader arm with the open-loop intention; the encoder turns its planned velocity into
spikes; a decoder (default: the oracle, so the follower replays the leader exactly) drives the
follower. Each trajectory becomes one trial of the file, in the DANDI 000070 layout of
:mod:`jenkins_env.evaluation.nwb_export`, readable by :func:`jenkins_env.data.read_session`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.errors import JenkinsError


def generate(
    out,
    *,
    encoder: str = "transformer",
    trajectory: str = "center-out",
    seconds: float | None = None,
    decoder="oracle",
    seed: int = 0,
    progress: bool = False,
) -> dict:
    """Write the session for ``trajectory`` to ``out``; return a summary of what was written
    (``progress``: a bar over the trajectories on stderr)."""
    import sys

    from tqdm import tqdm

    from jenkins_env.demo import trajectories
    from jenkins_env.evaluation.controllers import resolve_decoder
    from jenkins_env.evaluation.metrics import r2_score
    from jenkins_env.evaluation.nwb_export import write_episodes
    from jenkins_env.evaluation.runner import (
        Recording,
        describe_encoder,
        make_envs,
        run_wave,
        score_episode,
        to_trace,
    )
    from jenkins_env.evaluation.suite import Task

    if seconds is not None and not seconds > 0:
        raise ValueError(f"--seconds must be positive, got {seconds}")
    base = Task(
        "generate",
        "JenkinsTrack-v0",
        "track",
        seed,
        1,
        {"encoder": encoder, "intention": "open_loop"},
    )
    envs = make_envs(base, 1)
    traces = []
    try:
        config = envs.unwrapped.config
        controller = resolve_decoder(
            decoder, n_units=envs.unwrapped.n_units, action_limit=config.action_limit
        )
        runs = trajectories(trajectory, config)
        bar = tqdm(runs, desc="generate", unit="trial", disable=not progress, file=sys.stderr)
        for k, (label, path, duration) in enumerate(bar):
            duration = duration if seconds is None else min(duration, seconds)
            recording = Recording(replace(base, name=label, seed=seed + k), k, seed + k)
            run_wave(envs, controller, [recording], options={"path": path, "duration_s": duration})
            episode = score_episode(recording, config)
            if episode.failed:
                raise JenkinsError(f"the decoder failed: {episode.describe_failure()}")
            traces.append(to_trace(recording, config, episode))
        n_units = envs.unwrapped.n_units
        encoder_name = describe_encoder(envs.unwrapped.encoder)
    finally:
        envs.close()
    path = write_episodes(
        out, traces, n_units=n_units, seed=seed, encoder=encoder_name, decoder=controller.name
    )
    counts = np.concatenate([t.counts for t in traces])
    return {
        "out": str(path),
        "trajectories": list(dict.fromkeys(t.task for t in traces)),  # a block's trials share one
        "n_trials": len(traces),
        "n_units": n_units,
        "n_bins": len(counts),
        "seconds": len(counts) * BIN_S,
        "mean_rate_hz": float(counts.mean() / BIN_S),
        "decoded_velocity_r2": r2_score(
            np.concatenate([t.intended for t in traces]),
            np.concatenate([t.decoded for t in traces]),
        ),
    }
