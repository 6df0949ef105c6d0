"""Closed-loop evaluation: score any decoder on the Jenkins envs with the metrics BCI papers report.

``evaluate(decoder, suite="reach-v0") -> Report`` runs a fixed, versioned suite
(:mod:`~jenkins_env.evaluation.suite`) through the vector env and scores it
(:mod:`~jenkins_env.evaluation.metrics`); ``Report.compare(previous)`` lists what got worse.
The command line is ``jenkins eval env``; ``jenkins generate`` writes synthetic sessions.
"""

from jenkins_env.evaluation.report import Report
from jenkins_env.evaluation.runner import evaluate
from jenkins_env.evaluation.suite import SUITES, Suite, Task, get_suite

__all__ = ["SUITES", "Report", "Suite", "Task", "evaluate", "get_suite"]
