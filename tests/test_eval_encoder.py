"""``jenkins eval encoder``'s velocity fidelity per movement kind, and the gain and lag metrics."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from jenkins_env.decoders.evaluate import kind_selections, speed_selections
from jenkins_env.encoders.velocity_fidelity import held_lookahead, velocity_fidelity
from jenkins_env.evaluation.metrics import lagged_pairs, r2_at_best_lag, velocity_gain


def test_gain_is_the_least_squares_slope():
    rng = np.random.default_rng(0)
    true = rng.normal(size=(500, 2))
    assert velocity_gain(true, 0.4 * true + 0.3) == pytest.approx(0.4)
    noisy = 0.7 * true + rng.normal(scale=0.5, size=true.shape)
    slope = np.polyfit(true.ravel(), noisy.ravel(), 1)[0]
    assert velocity_gain(true, noisy) == pytest.approx(slope, abs=0.02)
    assert np.isnan(velocity_gain(np.ones((5, 2)), rng.normal(size=(5, 2))))


def test_best_lag_finds_a_trailing_prediction_without_crossing_trials():
    rng = np.random.default_rng(1)
    true = np.cumsum(rng.normal(size=(200, 2)), axis=0)
    starts = np.array([0, 120, 200])
    trailing = np.empty_like(true)
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        trailing[lo + 3 : hi] = true[lo : hi - 3]  # decoded = true 3 bins late
        trailing[lo : lo + 3] = true[lo]
    score, lag = r2_at_best_lag(true, trailing, 6, starts)
    assert lag == 3 and score == pytest.approx(1.0)
    rows = lagged_pairs(200, 3, starts)
    assert rows.max() + 3 < 200 and not np.any((rows < 120) & (rows + 3 >= 120))
    assert len(rows) == 200 - 2 * 3


def test_held_lookahead_repeats_the_current_velocity():
    velocity = np.arange(10, dtype=float).reshape(5, 2)
    windows = held_lookahead(velocity, bins=4)
    assert windows.shape == (5, 4, 2) and windows.dtype == np.float32
    assert np.all(windows == velocity[:, None, :])


class LinearDecoder:
    """Velocity read linearly from the four rectified-velocity 'units' of :func:`fake_test`."""

    kind = "mlp"

    def predict(self, counts, trial_starts=None):
        return np.column_stack([counts[:, 0] - counts[:, 1], counts[:, 2] - counts[:, 3]])


def fake_test():
    rng = np.random.default_rng(2)
    lengths = rng.integers(30, 60, 12)
    starts = np.concatenate([[0], np.cumsum(lengths)])
    # random walks scaled per trial so that the trials span the speed bands (m/s)
    scales = np.tile([0.01, 0.04, 0.06, 0.3], 3)
    velocity = np.concatenate(
        [
            s * np.cumsum(rng.normal(size=(n, 2)), axis=0)
            for n, s in zip(lengths, scales, strict=True)
        ]
    )
    counts = np.column_stack(
        [velocity[:, 0].clip(0), (-velocity[:, 0]).clip(0)]
        + [velocity[:, 1].clip(0), (-velocity[:, 1]).clip(0)]
    )
    kinds = np.array(["circle", "centre_out", "hold"] * 4)
    return SimpleNamespace(
        counts=counts, velocity=velocity, trial_starts=starts, trials=SimpleNamespace(kind=kinds)
    )


def delayed(counts, starts, bins):
    out = counts.copy()
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        out[lo + bins : hi] = counts[lo : hi - bins]
        out[lo : lo + bins] = counts[lo]
    return out


def test_kind_selections_hold_each_kinds_trials():
    test = fake_test()
    selections = kind_selections(test.trials.kind, test.trial_starts)
    assert set(selections) == {"all", "circle", "centre_out", "hold"}
    rows, starts = selections["hold"]
    lengths = np.diff(test.trial_starts)[2::3]
    assert len(rows) == lengths.sum() and starts.tolist() == [0, *np.cumsum(lengths)]
    assert rows[0] == test.trial_starts[2]


def test_faithful_spikes_score_as_recorded_ones_and_a_weak_encoder_is_flagged():
    test = fake_test()
    held = delayed(test.counts, test.trial_starts, 2)
    result = velocity_fidelity(
        {"mlp": LinearDecoder()}, test, test.counts[None], held[None], bin_s=0.02
    )
    assert result["max_lag_s"] == pytest.approx(0.12)
    for kind in ("all", "circle", "centre_out", "hold"):
        row = result["decoders"]["mlp"][kind]
        assert row["recorded"]["r2"] == pytest.approx(1.0)
        assert row["planned"]["r2_ratio"] == pytest.approx(1.0)
        assert row["planned"]["gain"] == pytest.approx(1.0)
        assert row["held"]["best_lag_bins"] == [2]
        assert row["held"]["r2_ratio"] == pytest.approx(1.0)
        assert row["held"]["r2"] < row["held"]["r2_best_lag"]
    assert result["kinds"]["hold"]["n_trials"] == 4
    assert len(result["kinds"]["circle"]["velocity_variance_m2_s2"]) == 2
    # The same rows per speed band: every trial in exactly one band, each band as faithful.
    bands = speed_selections(test.velocity, test.trial_starts)
    assert set(result["speeds"]) == set(bands) and len(bands) > 2
    assert sum(result["speeds"][band]["n_trials"] for band in bands) == 12
    for band in bands:
        row = result["decoders_by_speed"]["mlp"][band]
        assert row["planned"]["r2_ratio"] == pytest.approx(1.0)
        assert row["held"]["best_lag_bins"] == [2]
    assert result["acceptance"]["within_band"] and result["acceptance"]["decoders"] == ["mlp"]

    weak = 0.5 * test.counts + 0.5 * np.random.default_rng(3).normal(size=test.counts.shape)
    result = velocity_fidelity(
        {"ridge": LinearDecoder()}, test, np.stack([weak, weak]), held[None], bin_s=0.02
    )
    planned = result["decoders"]["ridge"]["circle"]["planned"]
    assert planned["gain"] == pytest.approx(0.5, abs=0.05) and len(planned["r2_per_stream"]) == 2
    assert not result["acceptance"]["within_band"]
    assert any("/planned" in entry for entry in result["acceptance"]["outside_band"])
    slowest = result["decoders_by_speed"]["ridge"][min(bands)]["planned"]
    assert slowest["r2_ratio"] < 0.9  # the weak encoder shows in the speed rows too
    json.dumps(result)  # JSON-able as the command prints it


def test_eval_encoder_command_reports_each_kind_of_the_held_out_split(tiny_nwb, tmp_path):
    """The command end to end on a tiny session: an analytic encoder and decoders fit here."""
    import contextlib
    import io

    from jenkins_env.checkpoint import save_checkpoint
    from jenkins_env.commands.eval_encoder import main
    from jenkins_env.data import read_session, split_session
    from jenkins_env.decoders import KalmanConfig, RidgeConfig, session_episodes
    from jenkins_env.encoders import AnalyticEncoder

    session = read_session(tiny_nwb)
    parts = split_session(session)
    train = parts["train"]
    encoder = AnalyticEncoder.fit(train.counts, train.velocity, train.trial_starts)
    checkpoint = encoder.to_checkpoint()
    save_checkpoint(tmp_path / "stranger", checkpoint)  # its card names no training data
    checkpoint.card["data"] = {"fingerprint": session.fingerprint}
    save_checkpoint(tmp_path / "encoder", checkpoint)
    episodes = session_episodes(train)
    for name, config in (("ridge", RidgeConfig()), ("kalman", KalmanConfig(lags_bins=(2,)))):
        save_checkpoint(tmp_path / name, config.fit(episodes).to_checkpoint())
    argv = ["--nwb", str(tiny_nwb), "--encoder", str(tmp_path / "encoder"), "--seconds", "30"]
    argv += ["--decoders", f"{tmp_path / 'ridge'},{tmp_path / 'kalman'}", "--json"]
    buffer, errors = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(errors):
        main(argv)
    result = json.loads(buffer.getvalue().strip().splitlines()[-1])
    assert result["same_data_as_training"] and "warning" not in errors.getvalue()
    fidelity = result["velocity_fidelity"]
    test_kinds = set(parts["test"].trials.kind.tolist())
    assert set(fidelity["kinds"]) == test_kinds | {"all"}
    assert fidelity["kinds"]["all"]["n_bins"] == parts["test"].n_bins
    assert sum(band["n_bins"] for band in fidelity["speeds"].values()) == parts["test"].n_bins
    assert set(fidelity["decoders_by_speed"][str(tmp_path / "ridge")]) == set(fidelity["speeds"])
    for name in (str(tmp_path / "ridge"), str(tmp_path / "kalman")):
        for kind in test_kinds:
            row = fidelity["decoders"][name][kind]
            assert set(row) == {"recorded", "planned", "held"}
            assert len(row["held"]["best_lag_bins"]) == 2  # one per stream
            assert all(0 <= lag <= 6 for lag in row["held"]["best_lag_bins"])
            assert row["held"]["r2_best_lag"] >= row["held"]["r2"]
    # The band judges the ridge (and MLP) kinds, not the Kalman filter.
    assert fidelity["acceptance"]["decoders"] == [str(tmp_path / "ridge")]

    # An encoder fit elsewhere is scored, with a warning that its units are not these.
    argv = ["--nwb", str(tiny_nwb), "--encoder", str(tmp_path / "stranger"), "--seconds", "30"]
    buffer, errors = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(errors):
        main([*argv, "--decoders", "none", "--json"])
    assert not json.loads(buffer.getvalue().strip().splitlines()[-1])["same_data_as_training"]
    assert "compare different neurons" in errors.getvalue()
    assert "jenkins train encoder --nwb" in errors.getvalue()
