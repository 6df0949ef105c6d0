"""Encoder model, streaming cache, sampling, analytic fit and loading (on arrays made here)."""

import numpy as np
import pytest
import torch

from jenkins_env.encoders import AnalyticEncoder, TransformerEncoder, load_encoder
from jenkins_env.encoders.lookahead import lookahead_windows
from jenkins_env.encoders.model import SpikeTransformer, TransformerConfig, empty_cache
from jenkins_env.encoders.ring_stepper import EXP_SAFE_SCORE, FoldedWeights, RingStepper
from jenkins_env.encoders.sampling import sample_counts
from jenkins_env.errors import CheckpointError
from jenkins_env.train.encoder import TrainConfig, train_transformer
from jenkins_env.train.encoder import free_run_deviation as evaluate_free_run
from jenkins_env.train.tokens import TokenStream, evaluate, marginal_log_probs

N_UNITS = 12


def toy_session(n_bins=3000, n_units=N_UNITS, lead=5, seed=0):
    """Smooth random hand velocity (m/s) and Poisson units cosine-tuned to it ``lead`` bins ahead."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(n_bins + lead, 2))
    kernel = np.hanning(25) / np.hanning(25).sum()
    velocity = np.stack([np.convolve(noise[:, d], kernel, "same") for d in range(2)], 1) * 0.5
    angles = rng.uniform(0, 2 * np.pi, n_units)
    tuning = np.stack([np.cos(angles), np.sin(angles)], 1) * 8.0
    base = np.log(rng.uniform(0.2, 1.0, n_units))
    log_rate = base + velocity[lead:] @ tuning.T
    counts = rng.poisson(np.exp(log_rate))
    return counts, velocity[:n_bins], np.exp(log_rate), tuning


def tiny_model(context=8, seed=0):
    torch.manual_seed(seed)
    cfg = TransformerConfig(n_units=N_UNITS, d_model=32, n_layers=2, n_heads=4, context=context)
    return SpikeTransformer(cfg).eval()


def tiny_card(model):
    return {"kind": "encoder/transformer", "n_units": N_UNITS, "config": model.cfg.to_dict()}


def test_tiny_model_loss_falls():
    counts, velocity, _, _ = toy_session()
    train = TokenStream.from_arrays(counts[:2400], velocity[:2400])
    val = TokenStream.from_arrays(counts[2400:], velocity[2400:])
    cfg = TransformerConfig(n_units=N_UNITS, d_model=32, n_layers=2, n_heads=4, context=16)
    untrained = evaluate(SpikeTransformer(cfg), val, "cpu")["loss"]
    model, history, summary = train_transformer(
        cfg, TrainConfig(epochs=6, batch_size=8, lr=3e-3, sampled_fraction=0.25), train, val
    )
    assert summary["epochs_run"] == 6
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    assert evaluate(model, val, "cpu")["loss"] < 0.8 * untrained


def test_the_saved_epoch_is_the_best_one_that_runs_stably_on_its_own(monkeypatch):
    import jenkins_env.train.encoder as training

    counts, velocity, _, _ = toy_session(n_bins=1200)
    train = TokenStream.from_arrays(counts[:900], velocity[:900])
    val = TokenStream.from_arrays(counts[900:], velocity[900:])
    deviations = iter([0.5, 0.1, 0.4, 0.3])  # only epoch 2 stays within 0.15 of the data's rate
    snapshots = []

    def fake_deviation(model, stream, seed):
        snapshots.append({k: v.clone() for k, v in model.state_dict().items()})
        return next(deviations)

    monkeypatch.setattr(training, "free_run_deviation", fake_deviation)
    cfg = TransformerConfig(n_units=N_UNITS, d_model=16, n_layers=1, n_heads=2, context=8)
    model, history, summary = train_transformer(
        cfg, TrainConfig(epochs=4, batch_size=4, lr=3e-3, free_run_bound=0.15), train, val
    )
    assert [h["free_run_deviation"] for h in history] == [0.5, 0.1, 0.4, 0.3]
    assert summary["best_epoch"] == 2
    for name, value in model.state_dict().items():
        assert torch.equal(value, snapshots[1][name]), name


def test_free_run_deviation_measures_a_generated_rate():
    counts, velocity, _, _ = toy_session(n_bins=600)
    stream = TokenStream.from_arrays(counts, velocity)
    untrained = evaluate_free_run(tiny_model(), stream, seed=0)
    assert untrained > 1.0  # near-uniform classes: several times the data's rate
    assert untrained == evaluate_free_run(tiny_model(), stream, seed=0)  # seeded
    marginal = tiny_model()  # draws each unit's recorded class histogram, whatever the input
    with torch.no_grad():
        marginal.head.weight.zero_()
        marginal.head.bias.copy_(marginal_log_probs(stream).reshape(-1))
    # Within 0.3 of each recorded window: theirs vary with the movement, the marginal's do not.
    assert evaluate_free_run(marginal, stream, seed=0) < 0.3


def test_held_lookahead_windows_repeat_the_current_velocity():
    counts, velocity, _, _ = toy_session(n_bins=400)
    stream = TokenStream.from_arrays(counts, velocity)
    starts = torch.tensor([0, 100, 250])
    held = torch.tensor([True, False, True])
    _, planned, _ = stream.windows(starts, 32, "cpu")
    prev, ahead, target = stream.windows(starts, 32, "cpu", held)
    assert torch.equal(ahead[1], planned[1])  # not held: the planned future
    for b in (0, 2):
        assert torch.equal(ahead[b], planned[b, :, :1].expand(-1, 40, -1))
        assert not torch.equal(ahead[b], planned[b])
    assert prev.shape == (3, 32, N_UNITS) and target.shape == (3, 32, N_UNITS)
    led = TokenStream.from_arrays(counts, velocity, held_row=3)  # counts lead by 3 bins
    _, ahead, _ = led.windows(starts, 32, "cpu", held)
    assert torch.equal(ahead[0], planned[0, :, 3:4].expand(-1, 40, -1))
    assert torch.equal(ahead[0, 0, 0], torch.as_tensor(velocity[3], dtype=torch.float32))
    with pytest.raises(ValueError, match="held_lookahead_fraction"):
        TrainConfig(held_lookahead_fraction=1.5)


def test_streaming_matches_full_sliding_window_forward():
    """The cache holds the last ``context`` tokens exactly, long after the window has slid."""
    model = tiny_model(context=8)
    rng = np.random.default_rng(1)
    steps = 40
    counts = torch.as_tensor(rng.poisson(1.0, (2, steps, N_UNITS)), dtype=torch.float32)
    ahead = torch.as_tensor(rng.normal(0, 0.1, (2, steps, 40, 2)), dtype=torch.float32)
    with torch.no_grad():
        full = model(counts, ahead)
        cache = empty_cache(model.cfg, 2)
        streamed = []
        for t in range(steps):
            logits, *cache = model.step(counts[:, t], ahead[:, t], *cache)
            streamed.append(logits)
    torch.testing.assert_close(torch.stack(streamed, 1), full, atol=1e-5, rtol=0)


@pytest.mark.parametrize("scale", [1.0, 12.0])
def test_ring_stepper_equals_the_reference_step_across_wraps_and_resets(scale):
    """The numpy stepper's ring wraps and streams reset; logits stay those of ``model.step``.

    ``scale`` 12 blows up the query and head weights until scores and logits could
    overflow ``exp``, so the shifted softmaxes run. Folding reorders float32 sums, so the
    logits agree to a few float32 ulps (1.2e-7) of the largest: up to 1e-6 of it here,
    checked at 4e-6.
    """
    model = tiny_model(context=8)
    with torch.no_grad():
        for block in model.blocks:
            block.qkv.weight[: model.cfg.d_model] *= scale
        model.head.weight *= 4 * scale
    folded = FoldedWeights(model)
    assert all(layer.shift_scores == (scale > 1) for layer in folded.layers)
    assert (folded.logit_bound > EXP_SAFE_SCORE) == (scale > 1)
    rng = np.random.default_rng(2)
    steps, streams = 60, 3
    counts = rng.poisson(1.0, (steps, streams, N_UNITS))
    ahead = rng.normal(0, 0.1, (steps, streams, 40, 2)).astype(np.float32)
    ring = RingStepper(folded, streams, length=16)  # wraps every 9 steps
    keys, values, valid = empty_cache(model.cfg, streams)
    with torch.no_grad():
        for t in range(steps):
            if t in (17, 20, 33):
                reset = [t % streams]
                ring.reset_streams(reset)
                keys[:, reset], values[:, reset], valid[reset] = 0.0, 0.0, 0.0
            if t == 45:
                ring.reset()
                keys, values, valid = empty_cache(model.cfg, streams)
            prev = torch.as_tensor(counts[t], dtype=torch.float32)
            expected, keys, values, valid = model.step(
                prev, torch.as_tensor(ahead[t]), keys, values, valid
            )
            got = ring.step(counts[t], ahead[t])
            size = expected.abs().max().item()
            np.testing.assert_allclose(got, expected.numpy(), atol=4e-6 * size, rtol=0)


@pytest.mark.parametrize("head_scale", [1.0, 40.0])
@pytest.mark.parametrize(("temperature", "streams"), [(0.7, 2), (1.0, 1)])
def test_transformer_probs_and_counts_follow_the_reference_logits(head_scale, temperature, streams):
    """Class probabilities are ``softmax(logits / temperature)`` of the reference step (with
    and without the shift by the largest logit), counts their inverse CDF at one uniform
    per unit."""
    model = tiny_model(context=8)
    with torch.no_grad():
        model.head.weight *= head_scale
    encoder = TransformerEncoder(model, tiny_card(model), temperature=temperature)
    encoder.reset(streams)
    rng = np.random.default_rng(4)
    ahead = rng.normal(0, 0.2, (20, streams, 40, 2)).astype(np.float32)
    draws = [np.random.default_rng(7 + i) for i in range(streams)]
    replay = [np.random.default_rng(7 + i) for i in range(streams)]
    cache = empty_cache(model.cfg, streams)
    prev = torch.zeros(streams, N_UNITS)
    with torch.no_grad():
        for t in range(20):
            counts = encoder.step(ahead[t], draws)
            logits, *cache = model.step(prev, torch.as_tensor(ahead[t]), *cache)
            scaled = logits.double() / temperature
            probs = torch.softmax(scaled, -1).numpy()
            # dp <= p (1 - p) d(logit) and the logits agree to 4e-6 of the largest
            tolerance = 1e-6 * scaled.abs().max().item() + 1e-7
            np.testing.assert_allclose(encoder.last_probs, probs, atol=tolerance, rtol=0)
            uniforms = np.stack([g.random(N_UNITS) for g in replay])
            cdf = np.cumsum(probs[..., :-1], axis=-1)
            np.testing.assert_array_equal(counts, (uniforms[..., None] >= cdf).sum(-1))
            prev = torch.as_tensor(counts, dtype=torch.float32)


def test_window_limits_what_the_model_sees():
    model = tiny_model(context=8)
    rng = np.random.default_rng(2)
    counts = torch.as_tensor(rng.poisson(1.0, (1, 30, N_UNITS)), dtype=torch.float32)
    ahead = torch.zeros(1, 30, 40, 2)
    changed = counts.clone()
    changed[0, :15] = 5.0  # the last token sees 2 layers x 7 bins back: tokens 15..29
    with torch.no_grad():
        torch.testing.assert_close(model(counts, ahead)[0, -1], model(changed, ahead)[0, -1])


def test_batched_equals_single_streams_and_reset_streams():
    model = tiny_model()
    ahead = np.random.default_rng(3).normal(0, 0.2, (30, 3, 40, 2)).astype(np.float32)
    batched = TransformerEncoder(model, tiny_card(model))
    batched.reset(3)
    rngs = [np.random.default_rng(10 + i) for i in range(3)]
    out = np.stack([batched.step(ahead[t], rngs) for t in range(30)])
    for i in range(3):
        single = TransformerEncoder(model, tiny_card(model))
        single.reset(1)
        rng = [np.random.default_rng(10 + i)]
        alone = np.stack([single.step(ahead[t, i : i + 1], rng)[0] for t in range(30)])
        np.testing.assert_array_equal(out[:, i], alone)
    assert out.dtype == np.int64 and out.shape == (30, 3, N_UNITS)

    batched.reset_streams([1])
    fresh = TransformerEncoder(model, tiny_card(model))
    fresh.reset(1)
    rngs = [np.random.default_rng(99 + i) for i in range(3)]
    after = batched.step(ahead[0], rngs)
    np.testing.assert_array_equal(
        after[1], fresh.step(ahead[0, 1:2], [np.random.default_rng(100)])[0]
    )
    np.testing.assert_array_equal(fresh.last_probs[0], batched.last_probs[1])  # same bits


def test_sampling_is_inverse_cdf_with_one_uniform_per_unit():
    probs = np.tile(np.array([0.5, 0.2, 0.1, 0.1, 0.05, 0.02, 0.01, 0.01, 0.01]), (1, 4000, 1))
    rng = np.random.default_rng(0)
    counts = sample_counts(probs, [rng])
    freq = np.bincount(counts[0], minlength=9) / counts.size
    np.testing.assert_allclose(freq, probs[0, 0], atol=0.03)
    check = np.random.default_rng(0)
    check.random(4000)
    assert rng.random() == check.random()


@pytest.mark.parametrize("streams", [1, 5])
def test_analytic_class_probs_and_sampling_are_the_reference_bits(streams):
    from jenkins_env.encoders.analytic import (
        CountClassProbs,
        count_class_probs,
        sample_class_major,
    )

    rng = np.random.default_rng(0)
    alpha = np.concatenate([np.zeros(5), rng.uniform(1e-7, 3.0, 43)])  # Poisson and NB units
    fast = CountClassProbs(alpha)
    for scale in (1e-4, 0.05, 0.5, 3.0, 40.0):
        rate = rng.exponential(scale, (streams, len(alpha)))
        reference, probs = count_class_probs(rate, alpha), fast(rate)
        assert probs.shape == reference.shape and probs.dtype == reference.dtype
        np.testing.assert_array_equal(probs, reference)  # bit for bit: no tolerance
        seeds = [np.random.default_rng(i) for i in range(streams)]
        again = [np.random.default_rng(i) for i in range(streams)]
        np.testing.assert_array_equal(
            sample_class_major(probs, seeds), sample_counts(reference, again)
        )


def test_step_rejects_bad_input():
    model = tiny_model()
    encoder = TransformerEncoder(model, tiny_card(model))
    encoder.reset(2)
    rngs = [np.random.default_rng(0), np.random.default_rng(1)]
    with pytest.raises(ValueError, match="lookahead must have shape"):
        encoder.step(np.zeros((2, 10, 2)), rngs)
    with pytest.raises(ValueError, match="NaN"):
        encoder.step(np.full((2, 40, 2), np.nan), rngs)
    with pytest.raises(ValueError, match="one per stream"):
        encoder.step(np.zeros((2, 40, 2)), rngs[:1])
    with pytest.raises(ValueError, match="streams"):
        encoder.reset_streams([5])


def test_analytic_fit_recovers_tuning():
    counts, velocity, true_rate, tuning = toy_session(n_bins=20000, lead=5)
    encoder = AnalyticEncoder.fit(counts, velocity)
    rate = encoder.rates(lookahead_windows(velocity))
    for unit in range(N_UNITS):
        assert np.corrcoef(rate[:, unit], true_rate[:, unit])[0, 1] > 0.9
    # preferred direction: the rate-weighted mean velocity 5 bins ahead points along the tuning
    ahead = lookahead_windows(velocity)[:, 5]
    preferred = (rate.T @ ahead) / rate.sum(0)[:, None]
    cosine = (preferred * tuning).sum(1) / np.linalg.norm(preferred, axis=1) / 8.0
    assert cosine.min() > 0.95
    assert np.all(encoder.alpha < 0.1)  # Poisson data: no over-dispersion fitted
    encoder.reset(2)
    out = encoder.step(
        lookahead_windows(velocity)[:2], [np.random.default_rng(i) for i in range(2)]
    )
    assert out.shape == (2, N_UNITS) and out.dtype == np.int64


def test_analytic_checkpoint_round_trip(tmp_path):
    from jenkins_env.checkpoint import save_checkpoint

    counts, velocity, _, _ = toy_session(n_bins=2000)
    encoder = AnalyticEncoder.fit(counts, velocity)
    loaded = load_encoder(save_checkpoint(tmp_path / "a", encoder.to_checkpoint()), n_units=N_UNITS)
    ahead = lookahead_windows(velocity)[:50]
    np.testing.assert_allclose(loaded.rates(ahead), encoder.rates(ahead))
    with pytest.raises(CheckpointError, match="n_units"):
        load_encoder(tmp_path / "a", n_units=N_UNITS + 1)


def test_load_encoder_errors_and_fallback(tmp_path, monkeypatch):
    with pytest.raises(CheckpointError, match="not a checkpoint"):
        load_encoder(tmp_path)
    with pytest.raises(CheckpointError, match="valid|shipped name"):
        load_encoder(str(tmp_path / "missing"))
    from jenkins_env import encoders

    shipped = encoders.model_path

    def no_transformer(name):
        return tmp_path / "nothing" if name == "encoder" else shipped(name)

    monkeypatch.setattr(encoders, "model_path", no_transformer)
    if not (shipped("encoder_analytic") / "card.json").is_file():
        pytest.skip("no shipped analytic encoder yet")
    with pytest.warns(UserWarning, match="jenkins train encoder"):
        fallback = load_encoder("transformer")
    assert isinstance(fallback, AnalyticEncoder)


def test_lookahead_windows_read_trial_starts_with_or_without_the_end():
    """The last trial is filled whether or not its end is given (it once stayed uninitialised)."""
    velocity = np.random.default_rng(0).normal(0, 0.2, (50, 2))
    bare = lookahead_windows(velocity, np.array([0, 20]))
    np.testing.assert_array_equal(bare, lookahead_windows(velocity, np.array([0, 20, 50])))
    np.testing.assert_array_equal(bare[49], np.repeat(velocity[49:].astype(np.float32), 40, 0))
    with pytest.raises(ValueError, match="trial_starts must start at 0"):
        lookahead_windows(velocity, np.array([5, 20]))
