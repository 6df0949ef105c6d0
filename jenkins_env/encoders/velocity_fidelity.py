"""Velocity fidelity per movement kind and per speed band: generated spikes read as recorded ones?

For each movement kind of the held-out trials (the trials table's ``kind``; ``all`` pools
them), each decoder is scored against the recorded hand velocity on three sets of spikes of
the same trials: the **recorded** spikes, spikes generated with the **planned** look-ahead
(the velocity of this bin and the next 39, as the env and the demo give the encoder) and
spikes generated with the **held** look-ahead (the current velocity repeated over all 40
bins, as the console and teleop give it: the future is unknown). Scores: R² and gain (the
least-squares slope of decoded on true velocity, :func:`jenkins_env.evaluation.metrics.velocity_gain`).
A held look-ahead cannot lead the movement, so the held rows also give the R² at the best
lag up to 120 ms (decoded trailing true). ``r2_ratio`` divides the generated R² (held: at
the best lag) by the recorded one; issue 13 asks it to lie within 0.9-1.1 for MLP and ridge
on every kind. The same rows per speed band (each trial by its median moving speed, the bands
of ``jenkins eval decoder``) say whether fidelity holds for slow movement too; they are the
only breakdown a recording without movement kinds (a real 000070 file: kind ``unknown``) has.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.constants import LOOKAHEAD_BINS
from jenkins_env.decoders.evaluate import kind_selections, speed_selections
from jenkins_env.evaluation.metrics import r2_at_best_lag, r2_score, velocity_gain

MAX_LAG_S = 0.12
"""Largest lag of decoded behind true velocity searched for the held look-ahead (s)."""

RATIO_BAND = (0.9, 1.1)
"""Accepted range of generated over recorded R² (issue 13)."""

ACCEPTANCE_DECODERS = ("mlp", "ridge")
"""Decoder kinds the ratio band applies to (issue 13)."""


def held_lookahead(velocity, bins: int = LOOKAHEAD_BINS) -> np.ndarray:
    """Look-ahead windows (T, bins, 2) float32 whose every row is the bin's own velocity (m/s)."""
    velocity = np.asarray(velocity, dtype=np.float32)
    return np.repeat(velocity[:, None, :], bins, axis=1)


def _scores(true, predicted_streams, starts, max_lag_bins: int | None) -> dict:
    """Mean over streams of R² and gain (and the best-lag R² when ``max_lag_bins`` is given)."""
    r2 = [r2_score(true, p) for p in predicted_streams]
    out = {
        "r2": float(np.mean(r2)),
        "gain": float(np.mean([velocity_gain(true, p) for p in predicted_streams])),
    }
    if len(predicted_streams) > 1:
        out["r2_per_stream"] = r2
    if max_lag_bins is not None:
        lagged = [r2_at_best_lag(true, p, max_lag_bins, starts) for p in predicted_streams]
        out["r2_best_lag"] = float(np.mean([score for score, _ in lagged]))
        out["best_lag_bins"] = [lag for _, lag in lagged]
    return out


def _ratio(generated: float, recorded: float) -> float:
    return generated / recorded if recorded > 0 else float("nan")


def velocity_fidelity(
    decoders: dict, test, planned: np.ndarray, held: np.ndarray, bin_s: float
) -> dict:
    """Every decoder's R² and gain on recorded, planned and held spikes of ``test``, per
    movement kind (``kinds``, ``decoders``) and per speed band (``speeds``, ``decoders_by_speed``).

    ``decoders``: name -> decoder. ``test``: the held-out session (``counts``, ``velocity``,
    ``trial_starts``, ``trials.kind``). ``planned`` / ``held``: generated counts
    (streams, T, U) of the same bins from the planned and the held look-ahead. The
    acceptance judges the kinds.
    """
    max_lag_bins = round(MAX_LAG_S / bin_s)
    by_kind = kind_selections(test.trials.kind, test.trial_starts)
    by_speed = speed_selections(test.velocity, test.trial_starts)
    scores, speed_scores = {}, {}
    for name, decoder in decoders.items():
        decoded = {
            "recorded": decoder.predict(test.counts, test.trial_starts)[None],
            "planned": np.stack([decoder.predict(c, test.trial_starts) for c in planned]),
            "held": np.stack([decoder.predict(c, test.trial_starts) for c in held]),
        }
        scores[name] = _group_scores(decoded, test.velocity, by_kind, max_lag_bins)
        speed_scores[name] = _group_scores(decoded, test.velocity, by_speed, max_lag_bins)
    return {
        "max_lag_s": max_lag_bins * bin_s,
        "kinds": _group_sizes(test.velocity, by_kind),
        "decoders": scores,
        "speeds": _group_sizes(test.velocity, by_speed),
        "decoders_by_speed": speed_scores,
        "acceptance": acceptance(
            {name: getattr(d, "kind", name) for name, d in decoders.items()}, scores
        ),
    }


def _group_sizes(velocity: np.ndarray, selections: dict) -> dict:
    """Trials, bins and velocity variance (m²/s² per axis) of each group of trials."""
    return {
        group: {
            "n_trials": len(starts) - 1,
            "n_bins": len(rows),
            "velocity_variance_m2_s2": velocity[rows].var(axis=0).tolist(),
        }
        for group, (rows, starts) in selections.items()
    }


def _group_scores(decoded: dict, velocity: np.ndarray, selections: dict, max_lag_bins) -> dict:
    """Per group: the recorded, planned and held scores of one decoder, and the two ratios."""
    per_group = {}
    for group, (rows, starts) in selections.items():
        true = velocity[rows]
        row = {
            source: _scores(
                true, values[:, rows], starts, max_lag_bins if source == "held" else None
            )
            for source, values in decoded.items()
        }
        recorded = row["recorded"]["r2"]
        row["planned"]["r2_ratio"] = _ratio(row["planned"]["r2"], recorded)
        row["held"]["r2_ratio"] = _ratio(row["held"]["r2_best_lag"], recorded)
        per_group[group] = row
    return per_group


def acceptance(decoder_kinds: dict[str, str], scores: dict) -> dict:
    """Which (decoder, movement kind, look-ahead) ratios fall outside the band.

    ``decoder_kinds``: decoder name -> its kind (``mlp``, ``ridge``, ...); only the
    :data:`ACCEPTANCE_DECODERS` kinds are judged.
    """
    low, high = RATIO_BAND
    checked = [name for name in scores if decoder_kinds[name] in ACCEPTANCE_DECODERS]
    outside = [
        f"{name}/{kind}/{source}: {row[source]['r2_ratio']:.3f}"
        for name in checked
        for kind, row in scores[name].items()
        for source in ("planned", "held")
        if not low <= row[source]["r2_ratio"] <= high
    ]
    return {
        "band": list(RATIO_BAND),
        "decoders": checked,
        "within_band": bool(checked) and not outside,
        "outside_band": outside,
    }
