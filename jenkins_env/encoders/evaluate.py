"""An encoder's closed-loop stability and fidelity on held-out movement (``jenkins eval encoder``).

The look-ahead is the held-out (test-split) trials' hand velocity back to back, repeated
to fill ``--seconds`` (default 600 s = 30,000 bins); ``--streams`` independent streams
generate from it with their own samples fed back. The first pass over the test trials is
compared with the recorded test spiking (LDNS statistics, per-condition PSTHs); the whole
run gives the population rate per window against the data's (the stability bound is 25 %).
The decoders (``--decoders``, default the three shipped ones) then read the test trials'
recorded spikes, that first pass (planned look-ahead) and one more pass generated with the
held look-ahead (the current velocity repeated), scored per movement kind and per speed band
(:mod:`jenkins_env.encoders.velocity_fidelity`).
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from jenkins_env.encoders import stats
from jenkins_env.encoders.lookahead import lookahead_windows
from jenkins_env.encoders.velocity_fidelity import held_lookahead, velocity_fidelity

STABILITY_BOUND = 0.25
"""Largest allowed relative deviation of a window's population rate from the data's."""

WINDOW_S = 30.0
"""Window of the population-rate stability check (s)."""

PSTH_WINDOW = (10, 30)
"""Bins before and after movement onset in the per-condition PSTHs (-200 ms .. +600 ms)."""


def repeat_trials(velocity: np.ndarray, n_bins: int) -> np.ndarray:
    """The velocity sequence (T, 2) repeated end to end and cut to ``n_bins`` bins."""
    reps = -(-n_bins // len(velocity))
    return np.tile(velocity, (reps, 1))[:n_bins]


def generate(
    encoder, lookahead: np.ndarray, n_streams: int, seed: int, progress: bool
) -> np.ndarray:
    """Counts (n_streams, T, U) from look-ahead windows (T, 40, 2), every stream from ``seed + i``."""
    rngs = [np.random.default_rng(seed + i) for i in range(n_streams)]
    encoder.reset(n_streams)
    out = np.empty((n_streams, len(lookahead), encoder.n_units), dtype=np.int64)
    for t in tqdm(range(len(lookahead)), desc="generating", unit="bin", disable=not progress):
        out[:, t] = encoder.step(
            np.broadcast_to(lookahead[t], (n_streams, *lookahead.shape[1:])), rngs
        )
    return out


def stability(counts: np.ndarray, data_rate_hz: float, bin_s: float, window_s=WINDOW_S) -> dict:
    """Population rate per ``window_s`` window of each stream, relative to the data's."""
    window = max(1, round(window_s / bin_s))
    ratios = (
        np.stack([stats.population_rate_windows(c, window, bin_s) for c in counts]) / data_rate_hz
    )
    minutes = (np.arange(ratios.shape[1]) + 0.5) * window * bin_s / 60
    slope = np.polyfit(minutes, ratios.mean(axis=0), 1)[0] if ratios.shape[1] > 1 else 0.0
    return {
        "window_s": window * bin_s,
        "data_rate_hz": data_rate_hz,
        "rate_ratio_per_window": ratios[0].round(4).tolist(),
        "rate_ratio_min": float(ratios.min()),
        "rate_ratio_max": float(ratios.max()),
        "drift_per_minute": float(slope),
        "bound": STABILITY_BOUND,
        "within_bound": bool(np.all(np.abs(ratios - 1) <= STABILITY_BOUND)),
    }


def fidelity(generated: np.ndarray, test, session) -> dict:
    """LDNS statistics and PSTH R² of generated test trials (streams, T, U) against the data."""
    pooled = generated.reshape(-1, generated.shape[-1])
    bin_s = session.bin_s
    trials = test.trials
    gen_psths = [
        stats.condition_psths(
            g, test.trial_starts, trials.move_onset_bin, trials.condition, PSTH_WINDOW
        )
        for g in generated
    ]
    mean_psth = {c: np.mean([p[c] for p in gen_psths], axis=0) for c in gen_psths[0]}
    data_psth = stats.condition_psths(
        session.counts,
        session.trial_starts,
        session.trials.move_onset_bin,
        session.trials.condition,
        PSTH_WINDOW,
    )
    return {
        "unit_rates": stats.rate_agreement(pooled, test.counts, bin_s),
        "fano_factor": {
            "generated": stats.fano_factor(pooled),
            "data": stats.fano_factor(test.counts),
        },
        "pairwise_correlation_rmse": stats.correlation_rmse(pooled, test.counts),
        "population_count_kl": stats.population_histogram_kl(pooled, test.counts),
        "psth_r2": stats.psth_r2(mean_psth, data_psth),
        "psth_conditions": len(set(mean_psth) & set(data_psth)),
    }


def evaluate_encoder(
    encoder,
    session,
    *,
    seconds: float,
    n_streams: int,
    decoders: tuple[str, ...] = (),
    seed=0,
    progress=False,
) -> dict:
    """Every stability and fidelity figure of ``encoder`` on ``session``'s test split.

    ``decoders``: names or folders of the decoders scored per movement kind (none: skipped).
    ``same_data_as_training`` says whether the encoder was fit to this session: if not, and
    the session's units are another recording's, the per-unit figures compare different neurons.
    """
    from jenkins_env.data import split_session
    from jenkins_env.decoders import load_decoder

    test = split_session(session)["test"]
    n_bins = max(round(seconds / session.bin_s), test.n_bins)
    ahead = lookahead_windows(repeat_trials(test.velocity, n_bins))
    started = time.perf_counter()
    counts = generate(encoder, ahead, n_streams, seed, progress)
    elapsed = time.perf_counter() - started
    data_rate = float(test.counts.mean() / session.bin_s)
    held_out = counts[:, : test.n_bins]
    result = {
        "encoder": encoder.card.get("kind"),
        "same_data_as_training": encoder.card.get("data", {}).get("fingerprint")
        == session.fingerprint,
        "n_units": encoder.n_units,
        "bins": n_bins,
        "streams": n_streams,
        "generation_ms_per_step": 1e3 * elapsed / n_bins,
        "test_trials": test.n_trials,
        "stability": stability(counts, data_rate, session.bin_s),
        **fidelity(held_out, test, session),
    }
    if decoders:
        loaded = {name: load_decoder(name, n_units=test.n_units) for name in decoders}
        held = generate(encoder, held_lookahead(test.velocity), n_streams, seed, progress)
        result["velocity_fidelity"] = velocity_fidelity(loaded, test, held_out, held, session.bin_s)
    return result
