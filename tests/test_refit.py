"""Closed-loop recalibration (ReFIT) and the gain sweep, on the analytic encoder, few episodes."""

import json
import re
from dataclasses import asdict

import numpy as np
import pytest

from jenkins_env.decoders import MLPConfig, load_decoder
from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation import calibration
from jenkins_env.evaluation.gain_sweep import GainPoint, choose_gain, parse_gains
from jenkins_env.evaluation.refit import refit, relabel
from jenkins_env.evaluation.suite import SUITES, Suite, Task, get_suite

TINY = {"rounds": 1, "episodes": 4, "seed": 3, "score_episodes": 2}


@pytest.fixture(scope="module")
def suite():
    return get_suite("reach-v4").with_env_kwargs(encoder="analytic")


def last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def _info(follower, goal, on_target=False, intended=(0.0, 0.0)):
    return {
        "follower_ee": np.array(follower),
        "goal": np.array(goal),
        "on_target": on_target,
        "intended_velocity": np.array(intended),
    }


def test_refit_labels_point_at_the_goal_keep_the_speed_and_stop_on_the_goal():
    infos = [
        _info((0.0, 0.0), (0.08, 0.0), intended=(0.1, 0.0)),  # reaching: decoded goes up
        _info((0.02, 0.02), (0.08, 0.02), intended=(0.2, 0.1)),  # decoded goes the wrong way
        _info((0.07, 0.0), (0.08, 0.0), on_target=True),  # on the target
        _info((0.005, 0.0), (0.0, 0.0)),  # before the go cue, holding at the centre
        _info((0.0, 0.0), (0.08, 0.0)),  # the info after the last step: no decoded bin
    ]
    decoded = np.array([[0.0, 0.3], [-0.1, 0.0], [0.2, 0.2], [0.05, 0.05]])
    labels = relabel(infos, decoded, "refit", target_window_m=0.02)
    assert labels.shape == (4, 2)
    np.testing.assert_allclose(labels[0], [0.3, 0.0])
    np.testing.assert_allclose(labels[1], [0.1, 0.0])
    np.testing.assert_array_equal(labels[2:], 0.0)
    rng = np.random.default_rng(0)
    many = [_info(rng.normal(0, 0.05, 2), rng.normal(0, 0.05, 2) + 0.1) for _ in range(50)]
    decoded = rng.normal(0, 0.3, (50, 2))
    labels = relabel(many, decoded, "refit", target_window_m=0.02)
    toward = np.array([i["goal"] - i["follower_ee"] for i in many])
    np.testing.assert_allclose(np.linalg.norm(labels, axis=1), np.linalg.norm(decoded, axis=1))
    cosine = np.sum(labels * toward, axis=1) / np.linalg.norm(labels, axis=1)
    np.testing.assert_allclose(cosine, np.linalg.norm(toward, axis=1))
    true = relabel(infos, np.zeros((4, 2)), "true", target_window_m=0.02)
    np.testing.assert_array_equal(true, [i["intended_velocity"] for i in infos[:4]])
    with pytest.raises(ValueError, match="labels must be one of"):
        relabel(infos, decoded[:4], "oracle", target_window_m=0.02)


def test_calibration_seeds_never_overlap_a_scoring_seed_or_each_other():
    scoring = set().union(*(calibration.scoring_seeds(s) for s in SUITES.values()))
    assert max(scoring) < calibration.SCORING_SEED_LIMIT
    full = SUITES["full-v4"]
    drawn = [
        calibration.refit_suite(full, seed, r, calibration.MAX_EPISODES_PER_TASK)
        for seed in (0, 1, calibration.MAX_USER_SEED)
        for r in (1, 2, calibration.MAX_ROUNDS)
    ]
    drawn.append(calibration.gain_suite(full, calibration.MAX_EPISODES_PER_TASK))
    seen = set()
    for calibration_suite in drawn:
        seeds = calibration.scoring_seeds(calibration_suite)
        assert not seeds & scoring and not seeds & seen
        seen |= seeds
    clash = Suite(
        "clash-v1",
        "a suite that scores on the gain-choice seeds",
        (Task("c", "JenkinsReach-v0", "reach", seed=calibration.GAIN_SEED_BASE, episodes=1),),
    )
    with pytest.raises(JenkinsError, match="overlap the scoring seeds of suite 'clash-v1'"):
        calibration.gain_suite(clash)
    with pytest.raises(ValueError, match="seed must be in"):
        calibration.refit_suite(full, calibration.MAX_USER_SEED + 1, 1, 1)


def test_refit_checkpoint_loads_as_a_decoder_folder_and_repeats_exactly(suite, tmp_path, capsys):
    from jenkins_env.commands.eval_env import main as eval_main
    from jenkins_env.commands.train_refit import main as refit_main

    out = tmp_path / "kalman-refit"
    common = ["--suite", "reach-v4", "--encoder", "analytic", "--num-envs", "4", "--json"]
    args = ["--decoder", "kalman", "--rounds", "1", "--episodes", "4", "--seed", "3"]
    args += ["--score-episodes", "2", "--no-original", "--out", str(out), *common]
    assert refit_main(args, "jenkins train refit") == 0
    result = last_json(capsys)
    assert [r["round"] for r in result["rounds"]] == [0, 1]
    first_seed = calibration.refit_first_seed(3, 1)
    assert result["rounds"][1]["collected"]["first_seeds"] == {"center-out": first_seed}
    assert result["rounds"][1]["training_bins"] == result["rounds"][1]["collected"]["bins"] > 0
    card = json.loads((out / "card.json").read_text())["refit"]
    assert (card["labels"], card["rounds"], card["episodes_per_task"]) == ("refit", 1, 4)
    assert card["seeds"] == [{"round": 1, "first_seeds": {"center-out": first_seed}}]
    assert card["scores"] == result["rounds"] and card["include_original"] is False

    refit_decoder = load_decoder(out)
    shipped = load_decoder("kalman")
    assert refit_decoder.kind == "kalman"
    assert any(
        not np.array_equal(a, shipped.weights()[k]) for k, a in refit_decoder.weights().items()
    )
    assert eval_main(["--decoder", str(out), "--episodes", "2", *common], "jenkins eval env") == 0
    scored = last_json(capsys)
    assert scored["success_rate"] == result["after"]["success_rate"]
    assert scored["itr_bits_per_s"] == pytest.approx(result["after"]["itr_bits_per_s"])

    again = refit("kalman", suite, labels="refit", include_original=False, num_envs=4, **TINY)
    assert [{**asdict(r), "fit_s": None} for r in again.rounds] == [
        {**r, "fit_s": None} for r in result["rounds"]
    ]
    for name, tensor in again.decoder.weights().items():
        np.testing.assert_array_equal(tensor, refit_decoder.weights()[name])


class _StepOnly:
    n_units = 192

    def reset(self):
        pass

    def step(self, counts):
        return np.zeros(2)


@pytest.mark.parametrize(
    "decoder, named",
    [("oracle", "fit()"), (_StepOnly(), "lacks fit()"), (MLPConfig(), "lacks reset(), step()")],
)
def test_a_decoder_that_cannot_be_refit_gets_one_clear_error(suite, decoder, named):
    with pytest.raises(JenkinsError, match=re.escape(named)) as error:
        refit(decoder, suite, **TINY, include_original=False)
    assert "cannot be refit" in str(error.value) and "fit protocol" in str(error.value)


def test_refit_command_reports_an_unfittable_decoder_as_one_json_error(tmp_path, capsys):
    from jenkins_env.commands.train_refit import main

    args = ["--decoder", "random", "--out", str(tmp_path / "x"), "--no-original", "--json"]
    assert main(args, "jenkins train refit") == 1
    assert "decoder 'random' cannot be refit" in last_json(capsys)["error"]
    assert not (tmp_path / "x").exists()


def test_gain_sweep_picks_the_best_gain_on_its_own_seeds_then_scores_the_suite(capsys):
    from jenkins_env.commands.eval_env import main

    args = ["--decoder", "oracle", "--suite", "reach-v4", "--encoder", "analytic"]
    args += ["--episodes", "2", "--gain-sweep", "0.3,1", "--num-envs", "2", "--json"]
    assert main(args, "jenkins eval env") == 0
    result = last_json(capsys)
    sweep = result["gain_sweep"]
    curve = {point["gain"]: point for point in sweep["curve"]}
    assert set(curve) == {0.3, 1.0}
    assert curve[1.0]["itr_bits_per_s"] > curve[0.3]["itr_bits_per_s"]  # a slow cursor costs bits
    assert sweep["chosen_gain"] == 1.0
    assert sweep["choice_seeds"] == {"center-out": calibration.GAIN_SEED_BASE}
    assert sweep["choice_episodes"] == {"center-out": 2}
    assert result["suite"] == "reach-v4+encoder=analytic+gain=1.0"


def test_gain_choice_prefers_itr_then_success_then_the_gain_nearest_one():
    def point(gain, success, itr):
        return GainPoint(gain, success, itr, 0.5)

    assert choose_gain([point(0.5, 1.0, 1.0), point(2.0, 0.9, 1.5)]) == 2.0
    assert choose_gain([point(0.5, 0.8, 1.0), point(2.0, 0.9, 1.0)]) == 2.0
    assert choose_gain([point(0.5, 1.0, 1.0), point(1.5, 1.0, 1.0)]) == 1.5
    assert choose_gain([point(0.5, 0.0, float("nan")), point(1.5, 0.0, 0.0)]) == 1.5
    assert parse_gains("0.5, 1,2") == (0.5, 1.0, 2.0)
    for bad in ("0.5,x", "0,1", "1,1", ""):
        with pytest.raises(ValueError, match="--gain-sweep"):
            parse_gains(bad)


def ridge_that_ran():
    """Toy episodes, a ridge fit on them, what it decoded on the first six, and those stacked."""
    from jenkins_env.decoders import Episode, RidgeConfig, stack_episodes

    rng = np.random.default_rng(0)
    tuning = rng.normal(0, 1.5, (2, 24))
    episodes = []
    for _ in range(10):
        velocity = np.cumsum(rng.normal(0, 0.02, (120, 2)), axis=0)
        counts = rng.poisson(np.exp(0.5 + velocity @ tuning).clip(0, 6))
        episodes.append(Episode(counts, velocity))
    running = RidgeConfig().fit(episodes)
    ran = [Episode(e.counts, running.predict(e.counts)) for e in episodes[:6]]
    return rng, episodes, running, ran, stack_episodes(ran)


def test_a_refit_that_keeps_speed_moves_as_fast_as_the_decoder_that_ran():
    from jenkins_env.decoders import Episode
    from jenkins_env.evaluation.metrics import velocity_gain
    from jenkins_env.evaluation.refit import fit_keeping_speed

    rng, episodes, running, ran, loop = ridge_that_ran()

    def speed(decoder):
        return velocity_gain(loop.velocity, decoder.predict(loop.counts, loop.starts))

    # ReFIT-like labels: the decoded velocity, zero on some bins (on the target)
    training = [Episode(e.counts, e.velocity * (rng.random((e.n_bins, 1)) > 0.3)) for e in ran]
    training += episodes[6:]
    plain = running.fit(training)
    kept, ratio = fit_keeping_speed(running, training, ran)
    assert 0.1 < ratio < 0.99 and speed(plain) == pytest.approx(ratio)
    assert speed(kept) == pytest.approx(1.0, abs=1e-6)


def test_keeping_speed_counts_only_the_bins_whose_label_moves():
    """Zero labels on the goal are followed, not taken for shrinkage to undo."""
    from jenkins_env.decoders import Episode, stack_episodes
    from jenkins_env.evaluation.metrics import velocity_gain
    from jenkins_env.evaluation.refit import fit_keeping_speed

    rng, episodes, running, ran, loop = ridge_that_ran()
    # on the goal the user holds still: the slowest 40% of bins get zero ReFIT labels
    still = np.quantile(np.linalg.norm(stack_episodes(episodes[:6]).velocity, axis=1), 0.4)
    labelled = [
        Episode(e.counts, r.velocity * (np.linalg.norm(e.velocity, axis=1, keepdims=True) >= still))
        for e, r in zip(episodes[:6], ran, strict=True)
    ]
    moving = np.linalg.norm(stack_episodes(labelled).velocity, axis=1) > 0
    training = labelled + episodes[6:]

    def speed(decoder, bins):
        return velocity_gain(loop.velocity[bins], decoder.predict(loop.counts, loop.starts)[bins])

    all_bins, ratio_all = fit_keeping_speed(running, training, ran)
    kept, ratio = fit_keeping_speed(running, training, ran, labelled)
    assert ratio_all < ratio < 0.99
    assert speed(running.fit(training), moving) == pytest.approx(ratio)
    assert speed(kept, moving) == pytest.approx(1.0, abs=1e-6)
    assert speed(all_bins, moving) > 1.01  # counting the held bins sped the reach up
