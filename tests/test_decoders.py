"""Decoders: batch equals streaming, the fit protocol, training beats the mean, bad input and
checkpoints refused."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from jenkins_env.decoders import (
    DECODERS,
    Decoder,
    Episode,
    Fittable,
    GRUConfig,
    KalmanConfig,
    KalmanDecoder,
    MLPConfig,
    RidgeConfig,
    fit_decoder,
    fit_gru,
    fit_kalman,
    fit_mlp,
    fit_ridge,
    load_decoder,
    session_episodes,
)
from jenkins_env.decoders.windows import StreamingWindowedLinear, windowed_linear
from jenkins_env.errors import CheckpointError, JenkinsError


def toy_session(n_trials=30, n_units=12, seed=0, lead_bins=3):
    """Linear-Poisson toy: cosine-tuned units lead a bell-shaped reach per trial by a few bins."""
    rng = np.random.default_rng(seed)
    lengths = rng.integers(40, 80, n_trials)
    starts = np.concatenate([[0], np.cumsum(lengths)])
    velocity, position = [], []
    for n in lengths:
        angle = rng.uniform(0, 2 * np.pi)
        speed = 0.3 * np.sin(np.pi * np.linspace(0, 1, n)) ** 2
        v = np.column_stack([np.cos(angle) * speed, np.sin(angle) * speed])
        velocity.append(v)
        position.append(np.cumsum(v, axis=0) * 0.02)
    velocity, position = np.concatenate(velocity), np.concatenate(position)
    preferred = rng.normal(size=(n_units, 2))
    preferred /= np.linalg.norm(preferred, axis=1, keepdims=True)
    ahead = np.concatenate([velocity[lead_bins:], np.zeros((lead_bins, 2))])
    counts = rng.poisson(np.clip(0.3 + 4 * ahead @ preferred.T, 0, None))
    return counts, position, velocity, starts


@pytest.fixture(scope="module")
def toy():
    return toy_session()


@pytest.fixture(scope="module")
def toy_decoders(toy):
    counts, position, velocity, starts = toy
    return {
        "mlp": fit_mlp(counts, velocity, starts, MLPConfig(epochs=2, lr=1e-3, window_bins=15)),
        "ridge": fit_ridge(counts, velocity, starts),
        "kalman": fit_kalman(counts, velocity, starts, KalmanConfig(lags_bins=(2,))),
        "gru": fit_gru(counts, velocity, starts, TINY_GRU),
    }


TINY_GRU = GRUConfig(epochs=2, hidden=16, members=2)


def stream(decoder, counts, starts):
    out = []
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        decoder.reset()
        out.extend(decoder.step(c) for c in counts[lo:hi])
    return np.array(out)


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_batch_equals_streaming(toy, toy_decoders, name):
    counts, _, _, starts = toy
    decoder = toy_decoders[name]
    assert isinstance(decoder, Decoder)
    batch = decoder.predict(counts, starts)
    assert batch.shape == (len(counts), 2)
    # Equal up to float32 rounding of the MLP and the GRU (BLAS sums in another order);
    # float64 otherwise.
    tol = 1e-5 if name in ("mlp", "gru") else 1e-10
    np.testing.assert_allclose(stream(decoder, counts, starts), batch, rtol=0, atol=tol)


def test_windows_never_cross_trials():
    rng = np.random.default_rng(1)
    weights, bias = rng.normal(size=(50, 3, 2)), rng.normal(size=2)
    counts = rng.poisson(1.0, (30, 3)).astype(float)
    joined = windowed_linear(counts, np.array([0, 10, 30]), weights, bias)
    alone = windowed_linear(counts[10:], np.array([0, 20]), weights, bias)
    np.testing.assert_allclose(joined[10:], alone)
    # The first bin of a trial sees only itself (the rest of the window is zero counts).
    np.testing.assert_allclose(joined[10], bias + counts[10] @ weights[0])
    # Weights big enough for the sparse streaming path (only the fired units' rows are read).
    wide = rng.normal(size=(50, 40, 400)).astype(np.float32)
    streaming = StreamingWindowedLinear(wide, np.zeros(400))
    sparse_counts = rng.poisson(0.1, (60, 40)).astype(float)
    batch = windowed_linear(sparse_counts, np.array([0, 60]), wide, np.zeros(400))
    np.testing.assert_allclose([streaming.step(c) for c in sparse_counts], batch, atol=1e-3)


def test_mlp_torch_module_matches_numpy(toy, toy_decoders):
    counts, _, _, starts = toy
    decoder = toy_decoders["mlp"]
    w = decoder.window_bins
    t = 70  # a bin whose whole window lies inside trial 0 or 1
    trial = np.searchsorted(starts, t, side="right") - 1
    t = max(t, starts[trial] + w - 1)
    window = torch.tensor(counts[t - w + 1 : t + 1][None], dtype=torch.float32)
    with torch.no_grad():
        expected = decoder.torch_module()(window).numpy()[0]
    np.testing.assert_allclose(decoder.predict(counts, starts)[t], expected, atol=1e-5)


def test_gru_torch_module_matches_numpy_and_states_never_cross_episodes(toy, toy_decoders):
    counts, _, _, starts = toy
    decoder = toy_decoders["gru"]
    batch = decoder.predict(counts, starts)
    trial = slice(starts[3], starts[4])
    with torch.no_grad():
        expected = decoder.torch_module()(torch.tensor(counts[trial][None], dtype=torch.float32))
    np.testing.assert_allclose(batch[trial], expected.numpy()[0], atol=1e-5)
    # An episode decodes the same alone as among others: each starts from a zero state.
    np.testing.assert_allclose(decoder.predict(counts[trial]), batch[trial], atol=1e-6)
    # ... while one long episode carries its state on into the same bins.
    assert not np.allclose(decoder.predict(counts)[trial], batch[trial], atol=1e-3)


def test_gru_training_is_deterministic_and_an_ensemble_is_the_mean_of_its_members(toy):
    counts, _, velocity, starts = toy
    a = fit_gru(counts, velocity, starts, replace(TINY_GRU, epochs=1, seed=3))
    b = fit_gru(counts, velocity, starts, replace(TINY_GRU, epochs=1, seed=3))
    assert all(torch.equal(a.weights()[k], b.weights()[k]) for k in a.weights())
    members = [
        fit_gru(counts, velocity, starts, replace(TINY_GRU, epochs=1, members=1, seed=seed))
        for seed in (3, 4)
    ]
    mean = np.mean([m.predict(counts, starts) for m in members], axis=0)
    np.testing.assert_allclose(a.predict(counts, starts), mean, atol=1e-6)
    assert a.config() == replace(TINY_GRU, epochs=1, seed=3)


def test_a_checkpoint_whose_weights_disagree_with_its_card_is_refused(toy_decoders):
    from jenkins_env.decoders import GRUDecoder, MLPDecoder

    gru, mlp = toy_decoders["gru"], toy_decoders["mlp"]
    for kind, decoder, hidden in (
        (GRUDecoder, gru, 2 * gru.card["hidden"]),
        (MLPDecoder, mlp, [2 * size for size in mlp.card["hidden"]]),
    ):
        with pytest.raises(CheckpointError, match="damaged: re-train it"):
            kind({**decoder.card, "hidden": hidden}, decoder.weights())
    # a folded ensemble's member reads only its own temporal filters; the streaming step relies on it
    crossed = dict(mlp.weights())
    crossed["0.weight"] = crossed["0.weight"].clone()
    crossed["0.weight"][0, -1] = 1.0  # member 0 reading the last member's last filter
    with pytest.raises(CheckpointError, match="other members' filters"):
        MLPDecoder(mlp.card, crossed)


def test_mlp_training_is_deterministic(toy):
    counts, _, velocity, starts = toy
    a = fit_mlp(counts, velocity, starts, MLPConfig(epochs=1, seed=3))
    b = fit_mlp(counts, velocity, starts, MLPConfig(epochs=1, seed=3))
    assert all(torch.equal(a.weights()[k], b.weights()[k]) for k in a.weights())


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_bad_input_gets_a_clear_error(toy_decoders, name):
    decoder = toy_decoders[name]
    with pytest.raises(ValueError, match="shape"):
        decoder.step(np.zeros(decoder.n_units + 1))
    with pytest.raises(ValueError, match="NaN"):
        decoder.step(np.full(decoder.n_units, np.nan))
    with pytest.raises(ValueError, match="shape"):
        decoder.predict(np.zeros((10, decoder.n_units - 1)))
    with pytest.raises(ValueError, match="trial_starts"):
        decoder.predict(np.zeros((10, decoder.n_units)), np.array([2, 5]))


def toy_episodes(toy):
    counts, _, velocity, starts = toy
    bounds = zip(starts[:-1], starts[1:], strict=True)
    return [Episode(counts[lo:hi], velocity[lo:hi]) for lo, hi in bounds]


def test_configs_fit_episodes_as_the_array_functions_fit_trials(toy):
    counts, _, velocity, starts = toy
    episodes = toy_episodes(toy)
    by_episodes = RidgeConfig().fit(episodes).weights()
    by_arrays = fit_ridge(counts, velocity, starts).weights()
    assert all(torch.equal(by_episodes[k], by_arrays[k]) for k in by_arrays)
    session = type("S", (), {"counts": counts, "velocity": velocity, "trial_starts": starts})
    assert [e.n_bins for e in session_episodes(session)] == np.diff(starts).tolist()
    mlp = MLPConfig(
        epochs=1, window_bins=7, temporal_filters=4, dropout=0.2, weight_decay=1e-4
    ).fit(episodes[:20])
    assert mlp.window_bins == 7 and mlp.card["training"]["n_episodes"] == 20
    assert isinstance(mlp, Fittable) and isinstance(RidgeConfig(), Fittable)


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_a_fitted_decoder_refits_with_its_own_settings(toy, toy_decoders, name):
    episodes = toy_episodes(toy)
    decoder = toy_decoders[name]
    before = {k: v.clone() for k, v in decoder.weights().items()}
    refit = fit_decoder(decoder, episodes[:15], validation=episodes[15:20])
    assert type(refit) is type(decoder) and refit is not decoder
    assert refit.card["training"]["n_bins"] == sum(e.n_bins for e in episodes[:15])
    assert refit.window_bins == decoder.window_bins
    assert all(torch.equal(before[k], v) for k, v in decoder.weights().items())  # unchanged
    if name == "kalman":  # without validation the fitted lag is kept
        assert decoder.fit(episodes[:15]).lag_bins == decoder.lag_bins == 2
    with pytest.raises(ValueError, match="units"):
        decoder.fit([Episode(np.zeros((5, decoder.n_units + 1)), np.zeros((5, 2)))])


READOUTS = {"mlp": {"4.weight", "4.bias"}, "gru": {"output.weight", "output.bias"}}


@pytest.mark.parametrize("name", sorted(READOUTS))
def test_a_fitted_network_refits_its_readout_in_closed_form(toy, toy_decoders, name):
    counts, _, _, starts = toy
    episodes = toy_episodes(toy)
    decoder = toy_decoders[name]
    refit = decoder.fit(episodes[:15])
    again = decoder.fit(episodes[:15])
    assert all(torch.equal(refit.weights()[k], again.weights()[k]) for k in refit.weights())
    weights = decoder.weights()
    changed = {k for k in weights if not torch.equal(weights[k], refit.weights()[k])}
    assert changed == READOUTS[name]  # the features stay, the readout is refit
    assert refit.card["normalisation"] == decoder.card["normalisation"]
    assert refit.card["training"]["readout_refit"]["times"] == 1
    assert refit.config() == decoder.config()  # the recipe stays
    assert refit.fit(episodes[:15]).card["training"]["readout_refit"]["times"] == 2
    # labelled with its own outputs, the least-squares readout gives the decoder back
    own = [Episode(e.counts, decoder.predict(e.counts)) for e in episodes]
    np.testing.assert_allclose(
        decoder.fit(own).predict(counts, starts), decoder.predict(counts, starts), atol=2e-3
    )
    # and labels twice as fast give a decoder twice as fast
    doubled = [Episode(e.counts, 2 * e.velocity) for e in own]
    np.testing.assert_allclose(
        decoder.fit(doubled).predict(counts, starts),
        2 * decoder.predict(counts, starts),
        atol=4e-3,
    )


def test_an_mlp_ensemble_is_the_mean_of_its_members(toy):
    counts, _, velocity, starts = toy
    small = MLPConfig(epochs=1, hidden=(16, 8), members=3)
    ensemble = fit_mlp(counts, velocity, starts, small)
    members = [
        fit_mlp(counts, velocity, starts, replace(small, members=1, seed=seed)) for seed in range(3)
    ]
    assert ensemble.card["hidden"] == [48, 24] and ensemble.config() == small
    mean = np.mean([m.predict(counts, starts) for m in members], axis=0)
    # float16 storage rounds the folded output layer (divided by 3) apart from each member's
    np.testing.assert_allclose(ensemble.predict(counts, starts), mean, atol=2e-3)
    np.testing.assert_allclose(
        stream(ensemble, counts, starts), ensemble.predict(counts, starts), atol=1e-5
    )
    between = 1 - torch.block_diag(*[torch.ones(8, 16)] * 3)
    assert torch.all(ensemble.weights()["2.weight"].float() * between == 0)  # members apart
    assert ensemble.fit(toy_episodes(toy)[:10]).config() == small


def test_what_cannot_be_fit_gets_one_clear_error(toy):
    class StepOnly:
        kind = "my-decoder"

        def reset(self): ...

        def step(self, counts):
            return np.zeros(2)

    with pytest.raises(JenkinsError, match=r"'my-decoder' cannot be fit: it lacks a fit\(episodes"):
        fit_decoder(StepOnly(), toy_episodes(toy))
    with pytest.raises(ValueError, match="no episodes"):
        RidgeConfig().fit([])
    with pytest.raises(ValueError, match="not an Episode"):
        RidgeConfig().fit([toy[0]])
    with pytest.raises(ValueError, match="velocity must be"):
        Episode(np.zeros((5, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="training episodes"):
        RidgeConfig().fit(toy_episodes(toy)[:3])


def test_kalman_dynamics_never_cross_an_episode_edge(toy):
    """Transitions, start state and observations are per episode: their order does not matter."""
    episodes = toy_episodes(toy)
    forward = KalmanConfig(lags_bins=(2,)).fit(episodes).weights()
    backward = KalmanConfig(lags_bins=(2,)).fit(episodes[::-1]).weights()
    for name in forward:
        np.testing.assert_allclose(forward[name], backward[name], rtol=1e-9, atol=1e-12)


def test_kalman_state_is_velocity_only_and_old_position_filters_still_load(toy_decoders):
    decoder = toy_decoders["kalman"]
    assert decoder.card["state"] == ["vx", "vy", "1"] and decoder.weights()["A"].shape == (3, 3)
    n, u = 5, decoder.n_units
    old = {
        "A": torch.eye(n),
        "W": torch.eye(n) * 1e-3,
        "H": torch.ones(u, n) * 0.1,
        "Q": torch.eye(u),
        "x0": torch.tensor([0.0, 0.0, 0.2, -0.1, 1.0]),
        "P0": torch.zeros(n, n),
    }
    card = {**decoder.card, "state": ["px", "py", "vx", "vy", "1"], "lag_bins": 0}
    position_filter = KalmanDecoder(card, old)
    # P0 = 0: the first bin returns the start state, whose velocity part is the output.
    np.testing.assert_allclose(position_filter.predict(np.ones((1, u))), [[0.2, -0.1]])
    assert position_filter.predict(np.ones((30, u))).shape == (30, 2)


def test_config_validation():
    with pytest.raises(ValueError, match="device"):
        MLPConfig(device="tpu")
    with pytest.raises(ValueError, match="epochs"):
        MLPConfig(epochs=0)


@pytest.fixture(scope="module")
def trained(tiny_nwb, tmp_path_factory):
    from jenkins_env.commands.train_decoder import main

    out = tmp_path_factory.mktemp("decoders")
    return out, _run(
        main,
        [
            "--nwb",
            str(tiny_nwb),
            "--out",
            str(out),
            "--epochs",
            "8",
            "--lr",
            "1e-3",
            *TINY_GRU_ARGS,
        ],
    )


TINY_GRU_ARGS = ("--gru-epochs", "40", "--gru-hidden", "16", "--gru-members", "1", "--json")


def _run(main, argv, code=0, prog="jenkins train decoder"):
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(argv, prog=prog) == code
    return json.loads(buffer.getvalue().strip().splitlines()[-1])


def test_training_beats_the_mean_on_held_out_trials(trained):
    out, result = trained
    assert set(result["r2"]) == set(DECODERS) and result["checkpoint"] == str(out / "mlp")
    for name in DECODERS:
        assert result["r2"][name] > 0.05, (name, result["r2"])
        assert set(result["r2_xy"][name]) == {"x", "y"}
        card = json.loads((out / name / "card.json").read_text())
        assert card["kind"] == f"decoder/{name}" and card["n_units"] == 24
        assert card["metrics"]["test"]["r2"] == pytest.approx(result["r2"][name])
        assert card["training_data"]["fingerprint"] and card["command"].startswith(
            "jenkins train decoder --nwb"
        )


def test_eval_command_reproduces_training_metrics(trained, tiny_nwb):
    from jenkins_env.commands.eval_decoder import main

    out, result = trained
    for name in DECODERS:
        scored = _run(main, ["--nwb", str(tiny_nwb), "--decoder", str(out / name), "--json"])
        assert scored["r2"] == pytest.approx(result["r2"][name], abs=1e-9)
        assert scored["same_data_as_training"] is True
        per_kind = scored["per_kind"]
        assert sum(row["n_bins"] for row in per_kind.values()) == scored["n_bins"]
        assert all(np.isfinite(row["r2"]) and row["n_trials"] >= 1 for row in per_kind.values())
        card = json.loads((out / name / "card.json").read_text())
        for kind, row in card["metrics"]["test"]["per_kind"].items():
            assert row == pytest.approx(per_kind[kind], abs=1e-9)
        per_speed = scored["per_speed"]
        assert sum(row["n_trials"] for row in per_speed.values()) == scored["n_trials"]
        assert sum(row["n_bins"] for row in per_speed.values()) == scored["n_bins"]


def test_speed_bands_sort_trials_by_their_speed_while_moving():
    from jenkins_env.decoders.evaluate import speed_selections

    # three trials: at rest (never moving), 0.15 m/s for half of it, 0.5 m/s
    speeds = [np.zeros(10), np.r_[np.zeros(10), np.full(10, 0.15)], np.full(5, 0.5)]
    velocity = np.concatenate([np.column_stack([s, np.zeros_like(s)]) for s in speeds])
    starts = np.array([0, 10, 30, 35])
    bands = speed_selections(velocity, starts)
    assert list(bands) == ["0-0.1 m/s", "0.1-0.2 m/s", "0.35+ m/s"]
    rows, band_starts = bands["0.1-0.2 m/s"]
    assert rows.tolist() == list(range(10, 30)) and band_starts.tolist() == [0, 20]


@pytest.fixture(scope="module")
def wide_nwb(tmp_path_factory):
    """A session with another unit count than ``tiny_nwb`` (96 instead of 24)."""
    from jenkins_env.data import synthesize_session

    return synthesize_session(
        tmp_path_factory.mktemp("wide") / "wide.nwb", n_trials=12, n_units=96, seed=2
    )


def test_mismatched_checkpoint_is_refused(trained, wide_nwb, tmp_path):
    from jenkins_env.commands.eval_decoder import main

    out, _ = trained
    with pytest.raises(CheckpointError, match="n_units: the checkpoint expects 24, given 96"):
        load_decoder(out / "mlp", n_units=96)
    with pytest.raises(CheckpointError, match="pass one folder"):
        load_decoder(out)
    with pytest.raises(CheckpointError, match="mlp, ridge, kalman"):
        load_decoder(tmp_path / "nowhere")
    error = _run(main, ["--nwb", str(wide_nwb), "--decoder", str(out / "ridge"), "--json"], code=1)
    assert "expects 24, given 96" in error["error"]


def test_same_command_trains_on_another_unit_count(wide_nwb, tmp_path):
    from jenkins_env.commands.train_decoder import main

    argv = ["--nwb", str(wide_nwb), "--out", str(tmp_path / "out"), "--epochs", "1"]
    argv += ["--gru-epochs", "1", "--gru-hidden", "8", "--gru-members", "1", "--json"]
    assert _run(main, argv)["n_units"] == 96
    assert load_decoder(tmp_path / "out" / "kalman", n_units=96).n_units == 96


def test_missing_shipped_checkpoint_says_how_to_train(monkeypatch, tmp_path):
    import jenkins_env.decoders.loading as loading

    monkeypatch.setattr(loading, "shipped_decoder_dir", lambda name: tmp_path / name)
    with pytest.raises(CheckpointError, match="jenkins train decoder"):
        load_decoder("ridge")


def test_the_shipped_names_are_the_registered_kinds():
    from jenkins_env.constants import SHIPPED_DECODERS

    assert SHIPPED_DECODERS == tuple(DECODERS)


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_shipped_decoders_load_and_refuse_other_unit_counts(name):
    from jenkins_env.data.session import MOVEMENT_KINDS

    decoder = load_decoder(name, n_units=192)
    assert decoder.card["training_data"]["embedded_default"] is True
    assert decoder.card["command"].startswith("jenkins train decoder")
    # Trained and scored on a session holding every movement kind (generator v3 or later).
    assert set(decoder.card["metrics"]["test"]["per_kind"]) == set(MOVEMENT_KINDS)
    assert decoder.step(np.zeros(192)).shape == (2,)
    with pytest.raises(CheckpointError, match="expects 192, given 150"):
        load_decoder(name, n_units=150)


def test_shipped_gru_stays_still_over_a_30000_bin_episode_of_unstructured_spikes():
    """Ten minutes without a reset (a long env episode): the state neither blows up nor drifts."""
    gru = load_decoder("gru")
    rates = np.asarray(gru.card["normalisation"]["count_mean"])
    velocity = gru.predict(np.random.default_rng(0).poisson(rates, (30_000, len(rates))))
    assert np.all(np.isfinite(velocity)) and np.abs(velocity).max() < 0.3  # m/s
    assert np.all(np.abs(velocity[-10_000:].mean(axis=0)) < 0.01)  # m/s: no drift at the end


def test_eval_decoder_rescores_a_shipped_card_on_the_embedded_session():
    from jenkins_env.commands.eval_decoder import main

    scored = _run(main, ["--decoder", "ridge", "--json"], prog="jenkins eval decoder")
    card = load_decoder("ridge").card
    assert scored["same_data_as_training"] is True
    assert scored["r2"] == pytest.approx(card["metrics"]["test"]["r2"], abs=1e-9)
    assert scored["nwb"] == card["training_data"]["file"]


def test_temporal_filters_run_as_the_network_they_trained_as(toy):
    """Stored as filters and a first layer on their outputs; the numpy decoder unfolds them over
    the window, the torch module (and so the ONNX export) applies them as trained."""
    counts, _, velocity, starts = toy
    config = MLPConfig(epochs=1, hidden=(16, 8), members=2, window_bins=9, temporal_filters=3)
    decoder = fit_mlp(counts, velocity, starts, config)
    weights = decoder.weights()
    assert weights["0.filters"].shape == (6, 9)  # two members' three filters
    assert weights["0.weight"].shape == (32, 6 * counts.shape[1])
    windows = np.stack([counts[t - 9 : t] for t in range(9, 60)]).astype(np.float32)
    module = decoder.torch_module().eval()
    with torch.no_grad():
        by_torch = module(torch.from_numpy(windows)).numpy()
    by_numpy = np.stack([decoder.predict(w, [0])[-1] for w in windows])
    np.testing.assert_allclose(by_numpy, by_torch, atol=1e-4)
    with pytest.raises(ValueError, match="temporal_filters"):
        MLPConfig(window_bins=3, temporal_filters=4)


def test_a_distilled_mlp_learns_its_teachers_velocity(toy, tmp_path):
    from jenkins_env.checkpoint import save_checkpoint

    counts, _, velocity, starts = toy
    episodes = toy_episodes(toy)
    teacher = fit_ridge(counts, velocity, starts)
    save_checkpoint(tmp_path / "ridge", teacher.to_checkpoint())
    config = MLPConfig(epochs=3, hidden=(32, 16), members=1, window_bins=6, temporal_filters=2)
    student = replace(config, teacher=str(tmp_path / "ridge")).fit(episodes)
    plain = config.fit(episodes)
    taught = teacher.predict(counts, starts)
    assert student.card["training"]["teacher"] == str(tmp_path / "ridge")
    # the student's output is nearer its teacher's than the one fitted to the recorded velocity
    near = np.mean((student.predict(counts, starts) - taught) ** 2)
    assert near < np.mean((plain.predict(counts, starts) - taught) ** 2)
    save_checkpoint(tmp_path / "narrow", fit_ridge(counts[:, :5], velocity, starts).to_checkpoint())
    with pytest.raises(ValueError, match="teacher"):
        replace(config, teacher=str(tmp_path / "narrow")).fit(episodes)


def test_labelled_sessions_are_fit_with_their_recorded_velocity(
    tiny_nwb, wide_nwb, tmp_path, monkeypatch
):
    import jenkins_env.decoders.mlp as mlp
    from jenkins_env.commands.train_decoder import main
    from jenkins_env.data import read_session, split_session, synthesize_session

    block = synthesize_session(tmp_path / "block.nwb", n_trials=30, n_units=24, seed=0)
    argv = ["--nwb", str(tiny_nwb), "--epochs", "1", "--members", "1", "--window-bins", "6"]
    argv += ["--temporal-filters", "2", "--gru-epochs", "1", "--gru-hidden", "8"]
    argv += ["--gru-members", "1", "--json"]
    fitted_on = []
    fit_mlp = mlp.fit_mlp
    monkeypatch.setattr(
        mlp,
        "fit_mlp",
        lambda counts, velocity, *rest: (
            fitted_on.append(velocity) or fit_mlp(counts, velocity, *rest)
        ),
    )
    result = _run(main, [*argv, "--out", str(tmp_path / "more"), "--labelled", str(block)])
    card = json.loads((tmp_path / "more" / "mlp" / "card.json").read_text())
    more, train = read_session(block), split_session(read_session(tiny_nwb))["train"]
    assert card["labelled_data"] == [more.described()]
    assert card["training"]["teacher"].endswith("gru") and "unlabeled_data" not in card
    assert card["training"]["n_bins"] == result["split"]["train"]["n_bins"] + more.n_bins
    velocity = fitted_on[-1]
    np.testing.assert_allclose(velocity[train.n_bins :], more.velocity, rtol=1e-6)  # recorded
    assert not np.allclose(velocity[: train.n_bins], train.velocity, atol=1e-3)  # distilled
    assert "labelled_data" not in json.loads(
        (tmp_path / "more" / "ridge" / "card.json").read_text()
    )
    error = _run(main, [*argv, "--out", str(tmp_path / "x"), "--labelled", str(wide_nwb)], 1)
    assert "labelled session" in error["error"] and "has 96 units" in error["error"]


def test_unlabeled_sessions_of_the_same_units_extend_the_mlps_distillation(
    tiny_nwb, wide_nwb, tmp_path
):
    from jenkins_env.commands.train_decoder import main
    from jenkins_env.data import read_session, synthesize_session

    same_units = synthesize_session(tmp_path / "more.nwb", n_trials=60, n_units=24, seed=0)
    other_units = synthesize_session(tmp_path / "other.nwb", n_trials=40, n_units=24, seed=1)
    argv = ["--nwb", str(tiny_nwb), "--epochs", "1", "--members", "1", "--window-bins", "6"]
    argv += ["--temporal-filters", "2", "--gru-epochs", "1", "--gru-hidden", "8"]
    argv += ["--gru-members", "1", "--json"]
    plain = _run(main, [*argv, "--out", str(tmp_path / "plain")])
    result = _run(main, [*argv, "--out", str(tmp_path / "more"), "--unlabeled", str(same_units)])
    card = json.loads((tmp_path / "more" / "mlp" / "card.json").read_text())
    more = read_session(same_units)
    assert card["unlabeled_data"] == [
        {"file": "more.nwb", "fingerprint": more.fingerprint, "n_units": 24,
         "n_trials": more.n_trials, "n_bins": more.n_bins}
    ]  # fmt: skip
    assert card["training"]["n_bins"] == result["split"]["train"]["n_bins"] + more.n_bins
    assert "unlabeled_data" not in json.loads(
        (tmp_path / "more" / "ridge" / "card.json").read_text()
    )
    assert plain["r2"]["ridge"] == result["r2"]["ridge"]  # only the MLP reads them
    error = _run(main, [*argv, "--out", str(tmp_path / "x"), "--unlabeled", str(other_units)], 1)
    assert "holds other neurons" in error["error"]
    error = _run(main, [*argv, "--out", str(tmp_path / "x"), "--unlabeled", str(wide_nwb)], 1)
    assert "has 96 units, the training trials 24" in error["error"]
    with pytest.raises(ValueError, match="need a teacher"):
        MLPConfig(unlabeled=(str(same_units),))
