"""A user's three-line CI test with the ``jenkins_baseline`` fixture, run by pytest itself."""

import textwrap

import pytest

pytest_plugins = ["pytester"]


@pytest.fixture(scope="module")
def encoder(tiny_nwb, tmp_path_factory):
    """An analytic encoder fitted on the tiny session, as a checkpoint folder."""
    from jenkins_env.checkpoint import save_checkpoint
    from jenkins_env.data import read_session
    from jenkins_env.encoders import AnalyticEncoder

    s = read_session(tiny_nwb)
    fitted = AnalyticEncoder.fit(s.counts, s.velocity, s.trial_starts)
    return save_checkpoint(tmp_path_factory.mktemp("encoder"), fitted.to_checkpoint())


def test_user_test_passes_on_its_baseline_and_fails_on_a_worse_decoder(pytester, encoder):
    from jenkins_env.evaluation import evaluate, get_suite

    suite = get_suite("reach-v4").with_env_kwargs(encoder=str(encoder), max_episode_s=1.6)
    baselines = pytester.mkdir("baselines")
    evaluate("oracle", suite=suite, episodes=2, num_envs=2).save(
        baselines / "test_decoder_keeps_its_scores.json"
    )
    pytester.makeconftest("from jenkins_env.testing import jenkins_baseline  # noqa: F401")
    pytester.makepyfile(
        test_user=textwrap.dedent(
            f"""
            from jenkins_env.evaluation.suite import get_suite
            SUITE = get_suite("reach-v4").with_env_kwargs(encoder={str(encoder)!r}, max_episode_s=1.6)

            def test_decoder_keeps_its_scores(jenkins_baseline):
                jenkins_baseline.check("oracle", suite=SUITE, episodes=2, num_envs=2)

            def test_a_worse_decoder_is_caught(jenkins_baseline):
                jenkins_baseline.check("random", suite=SUITE, episodes=2, num_envs=2,
                                       baseline="baselines/test_decoder_keeps_its_scores.json")

            def test_first_run_records_a_baseline(jenkins_baseline):
                jenkins_baseline.check("oracle", suite=SUITE, episodes=1, num_envs=1)
            """
        )
    )
    result = pytester.runpytest("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=2)
    result.stdout.fnmatch_lines(["*random got worse than the baseline*", "*success_rate*"])
    result.stdout.fnmatch_lines(["*no baseline at*wrote one from this run*"])
    assert (baselines / "test_first_run_records_a_baseline.json").is_file()
