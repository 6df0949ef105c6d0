"""Fidelity statistics of generated spiking against recorded spiking (counts in 20 ms bins).

The population statistics follow Kapoor et al. 2024 (LDNS): per-unit mean rates, Fano
factors, pairwise correlations and the histogram of the population spike count per bin.
"""

from __future__ import annotations

import numpy as np

from jenkins_env.evaluation.metrics import r2_score

FANO_BINS = 5
"""Bins summed into one counting window for the Fano factor and correlations (100 ms)."""


def window_counts(counts: np.ndarray, bins: int = FANO_BINS) -> np.ndarray:
    """Counts (T, U) summed over consecutive ``bins``-bin windows -> (T // bins, U)."""
    n = len(counts) // bins * bins
    return counts[:n].reshape(-1, bins, counts.shape[1]).sum(axis=1)


def unit_rates(counts: np.ndarray, bin_s: float) -> np.ndarray:
    """Mean rate of each unit (Hz)."""
    return counts.mean(axis=0) / bin_s


def rate_agreement(generated: np.ndarray, data: np.ndarray, bin_s: float) -> dict:
    """Per-unit mean rates: correlation, population ratio and median per-unit ratio."""
    gen, ref = unit_rates(generated, bin_s), unit_rates(data, bin_s)
    active = ref > 0
    return {
        "correlation": float(np.corrcoef(gen, ref)[0, 1]),
        "population_ratio": float(gen.sum() / ref.sum()),
        "median_unit_ratio": float(np.median(gen[active] / ref[active])),
        "generated_mean_hz": float(gen.mean()),
        "data_mean_hz": float(ref.mean()),
    }


def fano_factor(counts: np.ndarray, bins: int = FANO_BINS) -> float:
    """Median over active units of variance / mean of the counts in ``bins``-bin windows."""
    windows = window_counts(counts, bins)
    mean = windows.mean(axis=0)
    active = mean > 0
    return float(np.median(windows[:, active].var(axis=0) / mean[active]))


def pairwise_correlations(counts: np.ndarray, bins: int = FANO_BINS) -> np.ndarray:
    """Correlation coefficients of every unit pair (upper triangle) of windowed counts."""
    windows = window_counts(counts, bins).astype(float)
    std = windows.std(axis=0)
    z = (windows - windows.mean(axis=0)) / np.where(std > 0, std, 1.0)
    corr = z.T @ z / len(z)
    return corr[np.triu_indices(counts.shape[1], k=1)]


def correlation_rmse(generated: np.ndarray, data: np.ndarray) -> float:
    """RMSE between the pairwise correlations of generated and recorded counts."""
    diff = pairwise_correlations(generated) - pairwise_correlations(data)
    return float(np.sqrt(np.mean(diff**2)))


def population_histogram_kl(generated: np.ndarray, data: np.ndarray) -> float:
    """KL(data || generated) (nats) of the population spike count per bin (add-half smoothed)."""
    gen_total, ref_total = generated.sum(axis=1), data.sum(axis=1)
    size = int(max(gen_total.max(), ref_total.max())) + 1
    p = np.bincount(ref_total, minlength=size) + 0.5
    q = np.bincount(gen_total, minlength=size) + 0.5
    p, q = p / p.sum(), q / q.sum()
    return float(np.sum(p * np.log(p / q)))


def population_rate_windows(counts: np.ndarray, window_bins: int, bin_s: float) -> np.ndarray:
    """Mean rate per unit (Hz) of the population in consecutive ``window_bins`` windows."""
    n = len(counts) // window_bins * window_bins
    return counts[:n].reshape(-1, window_bins, counts.shape[1]).mean(axis=(1, 2)) / bin_s


def condition_psths(
    counts: np.ndarray,
    trial_starts: np.ndarray,
    align_bins: np.ndarray,
    conditions: np.ndarray,
    window: tuple[int, int],
    smooth_bins: float = 2.0,
) -> dict[int, np.ndarray]:
    """Trial-averaged, Gaussian-smoothed counts (time, U) per condition around an event.

    ``align_bins`` are per-trial event bins from each trial's start (negative = none);
    ``window`` is (bins before, bins after) the event. Trials whose window leaves the trial
    are skipped.
    """
    before, after = window
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / smooth_bins) ** 2)
    kernel /= kernel.sum()
    sums: dict[int, list[np.ndarray]] = {}
    for k, (start, stop) in enumerate(zip(trial_starts[:-1], trial_starts[1:], strict=True)):
        event = start + align_bins[k]
        if align_bins[k] < 0 or event - before < start or event + after > stop:
            continue
        sums.setdefault(int(conditions[k]), []).append(counts[event - before : event + after])
    psths = {}
    for condition, trials in sums.items():
        mean = np.mean(trials, axis=0).astype(float)
        psths[condition] = np.apply_along_axis(np.convolve, 0, mean, kernel, mode="same")
    return psths


def psth_r2(generated: dict[int, np.ndarray], data: dict[int, np.ndarray]) -> float:
    """R² of generated against recorded PSTHs over the shared conditions (all values pooled)."""
    shared = sorted(set(generated) & set(data))
    if not shared:
        return float("nan")
    truth = np.concatenate([data[c].ravel() for c in shared])
    pred = np.concatenate([generated[c].ravel() for c in shared])
    return r2_score(truth, pred)
