"""The closed-loop harness on a tiny suite: scores, determinism, failing decoders, NWB, CLI."""

import json

import numpy as np
import pytest

from jenkins_env.evaluation.controllers import DecoderFailure, resolve_decoder
from jenkins_env.evaluation.report import Report
from jenkins_env.evaluation.runner import evaluate
from jenkins_env.evaluation.suite import Suite, Task


@pytest.fixture(scope="module")
def fitted(tiny_nwb, tmp_path_factory):
    """An analytic encoder checkpoint and a ridge decoder fitted on the tiny session."""
    from jenkins_env.checkpoint import save_checkpoint
    from jenkins_env.data import read_session
    from jenkins_env.decoders import fit_ridge
    from jenkins_env.encoders import AnalyticEncoder

    session = read_session(tiny_nwb)
    encoder = AnalyticEncoder.fit(session.counts, session.velocity, session.trial_starts)
    folder = save_checkpoint(tmp_path_factory.mktemp("encoder"), encoder.to_checkpoint())
    return folder, fit_ridge(session.counts, session.velocity, session.trial_starts)


@pytest.fixture(scope="module")
def suite(fitted):
    kwargs = {"encoder": str(fitted[0]), "max_episode_s": 1.6}
    return Suite(
        "test-v1",
        "four short reaches and one short pursuit",
        (
            Task("center-out", "JenkinsReach-v0", "reach", seed=0, episodes=4, env_kwargs=kwargs),
            Task("pursuit", "JenkinsTrack-v0", "track", seed=50, episodes=1, env_kwargs=kwargs),
        ),
    )


@pytest.fixture(scope="module")
def oracle_run(suite, tmp_path_factory):
    """The oracle's report, its episodes saved as NWB."""
    path = tmp_path_factory.mktemp("episodes") / "oracle.nwb"
    return evaluate("oracle", suite=suite, num_envs=2, save_episodes=path), path


@pytest.fixture(scope="module")
def oracle_report(oracle_run):
    return oracle_run[0]


def test_oracle_acquires_every_target(oracle_report):
    reach = oracle_report.summary["center-out"]
    assert reach["success_rate"] == 1.0 and reach["failed_episodes"] == 0
    assert reach["decoded_velocity_r2"] == pytest.approx(1.0)
    assert reach["path_efficiency"] > 0.9
    # 8 cm to a 2 cm-radius target: log2(1 + 8/4) bits over a ~0.6 s acquisition
    assert 1.5 < reach["itr_bits_per_s"] < 6.0
    assert oracle_report.summary["pursuit"]["tracking_error_m"] < 0.01


def test_random_does_much_worse_than_the_oracle(suite, oracle_report):
    report = evaluate("random", suite=suite, num_envs=2)
    assert report.summary["center-out"]["success_rate"] < 0.5
    assert report.metric("itr_bits_per_s", "center-out") < oracle_report.metric(
        "itr_bits_per_s", "center-out"
    )
    worse = {(c.task, c.metric) for c in report.compare(oracle_report)}
    assert ("center-out", "success_rate") in worse


def test_same_decoder_same_suite_same_report_serial_or_vectorised(suite, fitted):
    serial = evaluate(fitted[1], suite=suite, num_envs=1)
    vectorised = evaluate(fitted[1], suite=suite, num_envs=4)
    assert serial == vectorised
    assert serial.to_json() == vectorised.to_json()


class Flaky:
    """A streaming decoder that misbehaves in one way at step 5 (the sixth call) of every episode."""

    def __init__(self, failure):
        self.failure = failure
        self.step_index = 0

    def reset(self):
        self.step_index = 0

    def step(self, counts):
        self.step_index += 1
        if self.step_index == 6:
            if self.failure == "raise":
                raise RuntimeError("out of cheese")
            return np.array([np.nan, 0.0]) if self.failure == "nan" else np.zeros(3)
        return np.zeros(2)


@pytest.mark.parametrize(
    ("failure", "message"),
    [
        ("raise", "decoder raised RuntimeError: out of cheese"),
        ("nan", "non-finite"),
        ("shape", "shape (3,)"),
    ],
)
def test_a_failing_decoder_fails_its_episodes_not_the_suite(suite, failure, message):
    one_task = Suite("one", "reaches", suite.tasks[:1]).with_episodes(2)
    report = evaluate(Flaky(failure), suite=one_task, num_envs=2)
    assert [(e.index, e.error_step) for e in report.failures] == [(0, 5), (1, 5)]
    assert all(message in e.describe_failure() for e in report.failures)
    assert "center-out episode 0 (seed 0) step 5" in report.failures[0].describe_failure()
    assert report.summary["center-out"]["success_rate"] == 0.0
    assert report.summary["center-out"]["failed_episodes"] == 2


def test_decoder_specs_resolve_or_say_what_is_valid():
    class Zero:
        def predict(self, observations, deterministic=True):
            return np.zeros((len(observations), 2)), None

    controller = resolve_decoder(Zero())
    assert controller.act([0, 1], np.zeros((2, 5)), [{}, {}])[1].tolist() == [0.0, 0.0]
    assert resolve_decoder("jenkins_env.policies:OraclePolicy").name.endswith("OraclePolicy")
    with pytest.raises(KeyError, match="oracle"):
        resolve_decoder("telepathy")
    with pytest.raises(Exception, match="is not a decoder"):
        resolve_decoder(object())

    class Bad(Zero):
        def predict(self, observations, deterministic=True):
            return np.zeros((len(observations), 3)), None

    errors = resolve_decoder(Bad()).act([0, 1], np.zeros((2, 5)), [{}, {}])
    assert all(isinstance(e, DecoderFailure) for e in errors)


def test_saved_episodes_read_back_through_the_data_reader(oracle_run):
    from pynwb import NWBHDF5IO

    from jenkins_env.data import read_session

    report, path = oracle_run
    session = read_session(path, valid_only=False)
    steps = [e.steps for e in report.episodes]
    assert session.n_trials == len(steps)
    np.testing.assert_array_equal(np.diff(session.trial_starts), steps)
    assert session.n_units == 24 and session.counts.sum() > 0
    with NWBHDF5IO(str(path), "r") as io:
        loop = io.read().processing["closed_loop"]
        intended = loop["intended_velocity"].data[:]
        decoded = loop["decoded_velocity"].data[:]
    np.testing.assert_allclose(decoded, intended, atol=1e-6)  # the oracle decodes perfectly
    assert len(decoded) == sum(steps)


def test_cli_scores_saves_and_compares_with_a_baseline(suite, fitted, tmp_path, capsys):
    from jenkins_env.commands.eval_env import main

    baseline = tmp_path / "oracle.json"
    args = ["--suite", "reach-v4", "--episodes", "1", "--encoder", str(fitted[0]), "--json"]
    assert main(["--decoder", "oracle", *args, "--report", str(baseline)], "jenkins eval env") == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first["success_rate"] == 1.0 and Report.load(baseline).decoder == "oracle"
    code = main(["--decoder", "random", *args, "--baseline", str(baseline)], "jenkins eval env")
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 1
    assert any(line.startswith("center-out success_rate") for line in result["worse_than_baseline"])
    assert main(["--decoder", "telepathy", *args], "jenkins eval env") == 1
    assert "valid decoders" in json.loads(capsys.readouterr().out.strip().splitlines()[-1])["error"]


def test_a_stable_baselines3_model_trained_on_windows_runs_on_the_suite(suite):
    import gymnasium as gym
    from stable_baselines3 import PPO

    env = gym.make("JenkinsReach-v0", obs_window=3, **suite.tasks[0].env_kwargs)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu")
    short = Suite("one", "reaches", suite.tasks[:1]).with_env_kwargs(max_episode_s=0.4)
    report = evaluate(model, suite=short.with_episodes(2), num_envs=2)
    env.close()
    assert report.failures == [] and report.decoder == "PPO"
    assert all(e.steps > 0 for e in report.episodes)


def test_generate_writes_a_session_the_reader_reads(fitted, tmp_path):
    from jenkins_env.commands.generate import main
    from jenkins_env.data import read_session

    csv = tmp_path / "line.csv"
    csv.write_text("t,x,y\n0,0,0\n0.3,0.05,0.02\n")
    out = tmp_path / "line.nwb"
    argv = ["--encoder", str(fitted[0]), "--trajectory", str(csv), "--seconds", "1.5"]
    assert main([*argv, "--out", str(out), "--json"], "jenkins generate") == 0
    session = read_session(out, valid_only=False)
    assert session.n_trials == 1 and session.n_bins == 65 and session.n_units == 24
    assert session.position[-1] == pytest.approx([0.05, 0.02], abs=0.01)  # 1 s lead-in + 0.3 s path
    assert main([*argv[:2], "--trajectory", "spiral", "--out", str(out)], "jenkins generate") == 1


def test_a_calibration_block_of_reaches_is_written_a_trial_a_reach(
    fitted, tmp_path, monkeypatch, capsys
):
    from jenkins_env import demo
    from jenkins_env.commands.generate import main
    from jenkins_env.data import read_session

    spec = demo.CALIBRATION_REACHES
    blocks = [demo.calibration_reaches(seed) for seed in (0, 1, 0)]
    assert len(blocks[0]) == spec["trials"]
    np.testing.assert_array_equal(blocks[0][5].points, blocks[2][5].points)
    assert not np.array_equal(blocks[0][5].points, blocks[1][5].points)
    targets = np.array([path.points[2] for path in blocks[0]])
    distance = np.linalg.norm(targets, axis=1)
    assert spec["distance_m"][0] <= distance.min() and distance.max() <= spec["distance_m"][1]
    angles = np.arctan2(targets[:, 1], targets[:, 0])
    assert np.histogram(angles, bins=8, range=(-np.pi, np.pi))[0].min() > 50  # every direction
    for path in blocks[0]:
        moves, holds = np.diff(path.times)[[1, 3]], np.diff(path.times)[[0, 2, 4]]
        assert np.all((spec["move_s"][0] <= moves) & (moves <= spec["move_s"][1]))
        assert np.all((spec["hold_s"][0] <= holds) & (holds <= spec["hold_s"][1]))

    monkeypatch.setitem(spec, "trials", 2)
    out = tmp_path / "block.nwb"
    argv = ["--encoder", str(fitted[0]), "--trajectory", "reaches:4", "--out", str(out), "--json"]
    assert main(argv, "jenkins generate") == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["trajectories"] == ["reaches:4"] and summary["n_trials"] == 2
    session = read_session(out, valid_only=False)
    paths = demo.calibration_reaches(4)
    assert session.n_trials == 2
    for k, path in enumerate(paths):  # each trial is its reach: out to the target and back
        position = session.position[session.trial_slice(k)]
        reach = np.linalg.norm(position, axis=1)
        assert reach.max() == pytest.approx(np.linalg.norm(path.points[2]), abs=0.01)
        assert len(position) == pytest.approx(path.duration_s / 0.02, abs=2)
