"""Decoder benchmarks: streaming step latency of the shipped decoders, training cost.

Latency is the median wall time of one ``step()`` (µs) on counts from the embedded
session's test trials, resetting at each trial start. Training cost is one MLP epoch (the
paper's batch 200) and one GRU member's epoch, in seconds per 1000 trials of that session
(they grow linearly with trials), and one ridge / Kalman fit on the same training trials
(ridge is dominated by its fixed-size eigendecompositions, so it is reported as is, not per
1000 trials; not in --quick).
"""

from __future__ import annotations

import time

import numpy as np
import torch


def _step_latency_us(decoder, counts, starts, n_steps: int) -> float:
    times = []
    trial_start = set(starts.tolist())
    for t in range(n_steps):
        if t in trial_start:
            decoder.reset()
        row = counts[t]
        begin = time.perf_counter()
        decoder.step(row)
        times.append(time.perf_counter() - begin)
    return float(np.median(times) * 1e6)


def run(ctx) -> dict:
    from jenkins_env.data import default_session_path, read_session, split_session
    from jenkins_env.decoders import (
        DECODERS,
        GRUConfig,
        MLPConfig,
        fit_gru,
        fit_kalman,
        fit_mlp,
        fit_ridge,
        load_decoder,
    )

    torch.set_num_threads(1)
    parts = split_session(read_session(default_session_path(progress=False)))
    test, train = parts["test"], parts["train"]
    n_steps = 1000 if ctx.quick else 5000
    result = {"n_units": test.n_units}
    for name in DECODERS:
        latency = _step_latency_us(load_decoder(name), test.counts, test.trial_starts, n_steps)
        result[f"{name}_step_us"] = latency
        result[f"{name}_steps_per_s_over_anchor"] = 1e6 / latency / ctx.anchor_steps_per_s
    subset = train.select(np.arange(50 if ctx.quick else 200))
    arrays = (subset.counts, subset.velocity, subset.trial_starts)
    per_1000 = 1000 / subset.n_trials
    warm = train.select(np.arange(3))
    fit_mlp(warm.counts, warm.velocity, warm.trial_starts, MLPConfig(epochs=1))  # torch start-up
    begin = time.perf_counter()
    fit_mlp(*arrays, MLPConfig(epochs=1))
    result["mlp_epoch_s_per_1000_trials"] = (time.perf_counter() - begin) * per_1000
    result["mlp_train_samples_per_s_over_anchor"] = (
        subset.n_bins / (result["mlp_epoch_s_per_1000_trials"] / per_1000) / ctx.anchor_steps_per_s
    )
    begin = time.perf_counter()
    fit_gru(*arrays, GRUConfig(epochs=1, members=1))
    result["gru_member_epoch_s_per_1000_trials"] = (time.perf_counter() - begin) * per_1000
    begin = time.perf_counter()
    fit_kalman(*arrays)
    result["kalman_fit_s"] = time.perf_counter() - begin
    if not ctx.quick:
        begin = time.perf_counter()
        fit_ridge(*arrays)
        result["ridge_fit_s"] = time.perf_counter() - begin
    result["fit_trials"] = subset.n_trials
    return result
