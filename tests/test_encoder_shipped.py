"""The shipped encoders: they load, and 10 minutes of closed-loop generation stays stable."""

import numpy as np
import pytest

from jenkins_env.constants import N_UNITS_JENKINS
from jenkins_env.encoders import AnalyticEncoder, TransformerEncoder, load_encoder
from jenkins_env.encoders.evaluate import STABILITY_BOUND, generate, repeat_trials, stability
from jenkins_env.encoders.lookahead import lookahead_windows


@pytest.fixture(scope="module")
def test_split():
    from jenkins_env.data import default_session_path, read_session, split_session

    return split_session(read_session(default_session_path()))["test"]


def test_shipped_encoders_load_with_their_cards():
    transformer = load_encoder("transformer", n_units=N_UNITS_JENKINS)
    assert isinstance(transformer, TransformerEncoder)
    card = transformer.card
    assert card["kind"] == "encoder/transformer" and card["bin_s"] == 0.02
    assert card["data"]["fingerprint"] and card["command"].startswith("jenkins train encoder")
    assert "no GPU" in card["training"]["budget"]
    assert isinstance(load_encoder("analytic", n_units=N_UNITS_JENKINS), AnalyticEncoder)


@pytest.mark.slow
def test_thirty_thousand_bins_stay_within_the_stability_bound(test_split):
    """30,000 generated bins (8 streams of 75 s, i.e. 58 attention windows each, on the
    held-out movements): no blow-up, no collapse (population rate within 25 % of the data's
    in every 15 s window). ``jenkins eval encoder`` runs one 30,000-bin stream."""
    encoder = load_encoder("transformer", n_units=N_UNITS_JENKINS)
    ahead = lookahead_windows(repeat_trials(test_split.velocity, 3_750))
    counts = generate(encoder, ahead, n_streams=8, seed=123, progress=False)
    data_rate = test_split.counts.mean() / test_split.bin_s
    result = stability(counts, data_rate, test_split.bin_s, window_s=15.0)
    assert counts.size == 30_000 * N_UNITS_JENKINS
    assert result["within_bound"], (result["rate_ratio_min"], result["rate_ratio_max"])
    assert abs(result["rate_ratio_max"] - 1) <= STABILITY_BOUND
    assert np.isfinite(encoder.last_probs).all()
