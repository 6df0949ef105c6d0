"""Suites are fixed and versioned; reports round-trip through JSON and list what got worse."""

import math

import pytest

from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation.report import Episode, Report
from jenkins_env.evaluation.suite import SUITES, Suite, Task, get_suite


def make_report(success=0.9, itr=1.5, ttt=0.6, suite="quick-v4") -> Report:
    definition = get_suite(suite).to_dict()
    summary = {
        "center-out": {
            "success_rate": success,
            "itr_bits_per_s": itr,
            "time_to_target_s": ttt,
            "dial_in_time_s": math.nan,
        },
        "pursuit": {"tracking_error_m": 0.01, "time_on_target": 0.5},
    }
    episodes = [
        Episode("center-out", 0, 1000, 120, {"success": 1.0, "path_efficiency": 0.8}),
        Episode("center-out", 1, 1001, 17, {}, error="decoder returned NaN", error_step=17),
    ]
    return Report(definition, "test", "0.1.0", summary, episodes)


def test_every_shipped_suite_is_well_formed():
    for name, suite in SUITES.items():
        assert suite.name == name and suite.name.endswith(tuple(f"-v{i}" for i in range(10)))
        assert Suite.from_dict(suite.to_dict()) == suite
        for task in suite.tasks:
            assert task.env_id in ("JenkinsReach-v0", "JenkinsTrack-v0")
            assert task.seeds() == list(range(task.seed, task.seed + task.episodes))


def test_suite_variants_rename_themselves():
    suite = get_suite("reach-v4")
    assert suite.with_episodes(3).tasks[0].episodes == 3
    variant = suite.with_env_kwargs(encoder="analytic")
    assert variant.name == "reach-v4+encoder=analytic"
    assert variant.tasks[0].env_kwargs == {**suite.tasks[0].env_kwargs, "encoder": "analytic"}
    assert get_suite(variant) is variant


def test_unknown_suite_lists_the_valid_ones():
    with pytest.raises(KeyError, match="reach-v4"):
        get_suite("reach-v9")
    with pytest.raises(ValueError, match="kind"):
        Task("x", "JenkinsReach-v0", "dance", 0, 1)


def test_report_round_trips_through_json(tmp_path):
    report = make_report()
    loaded = Report.load(report.save(tmp_path / "r.json"))
    assert loaded == report
    assert math.isnan(loaded.summary["center-out"]["dial_in_time_s"])
    assert [e.describe_failure() for e in loaded.failures] == [
        "center-out episode 1 (seed 1001) step 17: decoder returned NaN"
    ]


def test_compare_lists_only_what_got_worse():
    baseline = make_report()
    current = make_report(success=0.8, itr=1.7, ttt=0.7)
    worse = {(c.task, c.metric) for c in current.compare(baseline)}
    assert worse == {("center-out", "success_rate"), ("center-out", "time_to_target_s")}
    assert current.compare(baseline, tolerance=0.2) == []
    assert str(current.compare(baseline)[0]) == "center-out success_rate: 0.9 -> 0.8"


def test_compare_refuses_a_different_suite():
    with pytest.raises(JenkinsError, match="suite"):
        make_report().compare(make_report(suite="full-v4"))


def test_compare_refuses_a_baseline_run_on_another_encoder():
    analytic, transformer = make_report(), make_report()
    analytic.encoders = {"center-out": "encoder/analytic"}
    transformer.encoders = {"center-out": "encoder/transformer"}
    with pytest.raises(JenkinsError, match="encoder"):
        analytic.compare(transformer)


def test_headline_is_episode_weighted(tmp_path):
    report = make_report()
    assert report.headline()["success_rate"] == pytest.approx(0.9)
    assert math.isnan(report.headline()["decoded_velocity_r2"])


def test_bad_report_files_get_one_clear_message(tmp_path):
    with pytest.raises(JenkinsError, match="no report"):
        Report.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(JenkinsError, match="not a JSON report"):
        Report.load(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text("[1, 2]")
    with pytest.raises(JenkinsError, match="not a jenkins-env"):
        Report.load(tmp_path / "other.json")
