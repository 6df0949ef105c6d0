"""A pytest plugin for decoder CI: fail when closed-loop scores drop below a stored baseline.

A user's whole test::

    def test_my_decoder_keeps_its_scores(jenkins_baseline):
        jenkins_baseline.check(MyDecoder(), suite="quick-v4")

The baseline is ``baselines/<test name>.json`` next to the test file (or ``baseline=PATH``).
The first run writes it and fails asking you to commit it; later runs fail when success rate
or ITR (or the ``metrics`` you name) got worse than it, or when the decoder failed an episode,
and print what changed. Rewrite baselines with ``pytest --jenkins-update-baselines`` or
``JENKINS_UPDATE_BASELINES=1``.

Enable it with the ``pytest11`` entry point the package installs, or without it by importing
the fixture into a test module or conftest: ``from jenkins_env.testing import jenkins_baseline``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from jenkins_env.evaluation.suite import QUICK_SUITE

UPDATE_ENV = "JENKINS_UPDATE_BASELINES"
DEFAULT_METRICS = ("success_rate", "itr_bits_per_s")


def pytest_addoption(parser) -> None:
    parser.addoption(
        "--jenkins-update-baselines",
        action="store_true",
        default=False,
        help="rewrite jenkins-env decoder baselines instead of comparing with them",
    )


class BaselineCheck:
    """Runs an evaluation and compares it with the stored report of the same suite."""

    def __init__(self, directory: Path, name: str, update: bool):
        self.directory = directory
        self.name = name
        self.update = update

    def check(
        self,
        decoder,
        suite=QUICK_SUITE,
        *,
        baseline=None,
        metrics=DEFAULT_METRICS,
        tolerance: float = 0.0,
        **evaluate_kwargs,
    ):
        """Evaluate ``decoder`` on ``suite``; fail if ``metrics`` got worse; return the report.

        ``evaluate_kwargs`` go to :func:`jenkins_env.evaluation.evaluate` (``episodes``,
        ``num_envs``).
        """
        from jenkins_env.evaluation.report import Report
        from jenkins_env.evaluation.runner import evaluate

        path = Path(baseline) if baseline is not None else self.directory / f"{self.name}.json"
        report = evaluate(decoder, suite=suite, **evaluate_kwargs)
        if report.failures:
            pytest.fail(
                "the decoder failed during evaluation:\n  "
                + "\n  ".join(e.describe_failure() for e in report.failures),
                pytrace=False,
            )
        if self.update or not path.is_file():
            report.save(path)
            if not self.update:
                pytest.fail(
                    f"no baseline at {path}; wrote one from this run: commit it and run again",
                    pytrace=False,
                )
            return report
        worse = [c for c in report.compare(Report.load(path), tolerance) if c.metric in metrics]
        if worse:
            pytest.fail(
                f"{report.decoder} got worse than the baseline {path}:\n  "
                + "\n  ".join(map(str, worse)),
                pytrace=False,
            )
        return report


@pytest.fixture
def jenkins_baseline(request) -> BaselineCheck:
    """Check a decoder's closed-loop scores against ``baselines/<test name>.json``."""
    update = bool(request.config.getoption("jenkins_update_baselines", default=False))
    update = update or os.environ.get(UPDATE_ENV, "") not in ("", "0")
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    return BaselineCheck(Path(request.node.path).parent / "baselines", name, update)
