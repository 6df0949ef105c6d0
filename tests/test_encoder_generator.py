"""The ground-truth encoder runs the default session's own spiking model, one bin a step."""

import numpy as np
import pytest

from jenkins_env.data import synth
from jenkins_env.encoders import GeneratorEncoder, load_encoder
from jenkins_env.encoders.generator import LEAD_TIMES_S


@pytest.fixture(scope="module")
def small_model():
    return synth.spiking_model(synth.SynthConfig(n_trials=30, n_units=12, seed=3))


def _encoder(model):
    return GeneratorEncoder(model, {"kind": "encoder/generator", "n_units": 12})


def test_first_bin_rate_is_the_session_model_at_the_led_hand(small_model):
    """Gain 1 and no shared fluctuation in a stream's first bin: its expected count is the
    session's rate at the hand ``LEAD_S`` ahead, position integrated from the centre."""
    velocity = np.array([0.12, -0.05])
    encoder = _encoder(small_model)
    encoder.reset(1)
    encoder.step(np.tile(velocity, (1, 40, 1)), [np.random.default_rng(0)])
    mean = -np.log(encoder.last_probs[0, :, 0])  # Poisson: P(0) = exp(-mean)
    expected = np.zeros(12)
    for lead_s in LEAD_TIMES_S:
        x = np.zeros(synth.N_DRIVE)
        x[synth.KINEMATIC_COLUMNS] = synth.kinematic_drive(velocity[None], lead_s * velocity[None])[
            0
        ]
        expected += np.exp(x @ small_model.weights) * small_model.scale * synth.GRID_S
    np.testing.assert_allclose(mean, expected, rtol=1e-6)  # the look-ahead is float32


def test_batched_streams_equal_single_ones_and_reset_streams_restarts_one(small_model):
    ahead = np.random.default_rng(1).normal(0, 0.2, (40, 3, 40, 2))
    batched = _encoder(small_model)
    batched.reset(3)
    rngs = [np.random.default_rng(20 + i) for i in range(3)]
    out = np.stack([batched.step(ahead[t], rngs) for t in range(38)])
    for i in range(3):
        single = _encoder(small_model)
        single.reset(1)
        rng = [np.random.default_rng(20 + i)]
        alone = np.stack([single.step(ahead[t, i : i + 1], rng)[0] for t in range(38)])
        np.testing.assert_array_equal(out[:, i], alone)
    batched.reset_streams([1])  # stream 1 restarts out of step with the others' gain blocks
    fresh = _encoder(small_model)
    fresh.reset(1)
    rngs = [np.random.default_rng(7 + i) for i in range(3)]
    rng = [np.random.default_rng(8)]
    for t in range(12):
        after = batched.step(ahead[t], rngs)
        np.testing.assert_array_equal(after[1], fresh.step(ahead[t, 1:2], rng)[0])


def test_counts_are_overdispersed_at_rest_as_in_the_session(small_model):
    """Holding still, 100 ms counts have Fano about 1 + ``FANO_EXCESS_REST`` (shared
    fluctuations add a little more); a Poisson model would give 1."""
    encoder = _encoder(small_model)
    encoder.reset(1)
    rng = [np.random.default_rng(5)]
    counts = np.stack([encoder.step(np.zeros((1, 40, 2)), rng)[0] for _ in range(6000)])
    blocks = counts[5:].reshape(-1, 5, 12)[1:].sum(axis=1)  # whole gain blocks
    busy = blocks.mean(axis=0) > 0.5
    fano = blocks.var(axis=0)[busy] / blocks.mean(axis=0)[busy]
    assert 1.1 < np.median(fano) < 1.6, fano


def test_generator_spikes_decode_like_the_recorded_session():
    """The embedded session's own model, replaying its held-out continuous trials (centre-out
    trials also carry target-tuned terms it lacks): the shipped ridge decodes them as it
    decodes the recorded spikes, at the recorded rate."""
    from jenkins_env.data import default_session_path, read_session, split_session
    from jenkins_env.decoders import load_decoder
    from jenkins_env.encoders.evaluate import generate
    from jenkins_env.encoders.lookahead import lookahead_windows
    from jenkins_env.evaluation.metrics import r2_score

    session = read_session(default_session_path(progress=False))
    encoder = load_encoder("generator")
    assert encoder.card["data"]["fingerprint"] == session.fingerprint
    test = split_session(session)["test"]
    test = test.select(np.flatnonzero(test.trials.kind != "centre_out")[:24])
    starts = test.trial_starts[:-1]
    counts = generate(encoder, lookahead_windows(test.velocity, starts), 1, 0, False)[0]
    assert counts.mean() == pytest.approx(test.counts.mean(), rel=0.1)
    ridge = load_decoder("ridge")
    generated = r2_score(test.velocity, ridge.predict(counts, starts))
    recorded = r2_score(test.velocity, ridge.predict(test.counts, starts))
    assert 0.9 * recorded < generated < 1.1 * recorded, (generated, recorded)


def test_the_generator_has_the_default_sessions_units_only():
    from jenkins_env.errors import CheckpointError

    with pytest.raises(CheckpointError, match="default session's 192 units"):
        load_encoder("generator", n_units=96)


def test_the_env_runs_on_the_generator_and_repeats_a_seed():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import jenkins_env  # noqa: F401  (registers the env ids)

    env = gym.make("JenkinsReach-v0", encoder="generator")
    check_env(env.unwrapped, skip_render_check=True)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        spikes = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.array([0.1, -0.05], dtype=np.float32))
            spikes.append(obs)
        runs.append(np.stack(spikes))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].sum() > 0
    env.close()
