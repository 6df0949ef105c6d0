"""The suites: retired names point to their successors; pins match the shipped models."""

import pytest

from jenkins_env.envs.config import EnvConfig
from jenkins_env.errors import JenkinsError
from jenkins_env.evaluation.suite import (
    RETIRED,
    SHIPPED_ENCODER_SHA256,
    SUITES,
    check_pins,
    get_suite,
    shipped_encoder_sha256,
)


def test_retired_suites_name_their_successors():
    for old, (new, _why) in RETIRED.items():
        assert new in SUITES
        with pytest.raises(JenkinsError, match=new):
            get_suite(old)


def test_suites_pin_the_shipped_encoder():
    # Retraining models/encoder must come with a new suite version (and this pin).
    assert shipped_encoder_sha256() == SHIPPED_ENCODER_SHA256
    for suite in SUITES.values():
        check_pins(suite)


def test_changed_encoder_is_refused_unless_renamed():
    from dataclasses import replace

    suite = replace(get_suite("reach-v4"), encoder_sha256="0" * 64)
    with pytest.raises(JenkinsError, match="release a new suite version"):
        check_pins(suite)
    variant = suite.with_env_kwargs(encoder="analytic")
    assert variant.name == "reach-v4+encoder=analytic"
    check_pins(variant)


def test_every_task_writes_out_what_decides_its_score():
    decisive = {"decay", "smoothing_s", "gain", "intention", "visual_delay_s", "encoder"}
    for suite in SUITES.values():
        for task in suite.tasks:
            assert decisive <= set(task.env_kwargs), (suite.name, task.name)
            EnvConfig.from_kwargs(**task.env_kwargs)  # valid settings
