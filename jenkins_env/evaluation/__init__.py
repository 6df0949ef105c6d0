"""Closed-loop evaluation: score any decoder on the Jenkins envs with the metrics BCI papers report.

``evaluate(decoder, suite="reach-v4") -> Report`` runs a fixed, versioned suite
(:mod:`~jenkins_env.evaluation.suite`) through the vector env and scores it
(:mod:`~jenkins_env.evaluation.metrics`); ``Report.compare(previous)`` lists what got worse.
The command line is ``jenkins eval env``; ``jenkins generate`` writes synthetic sessions.
"""

from __future__ import annotations

import importlib

# Imported on first use, so the envs can use the metrics (the one success definition)
# without importing the runner, which imports the envs.
_EXPORTS = {
    "Report": "jenkins_env.evaluation.report",
    "evaluate": "jenkins_env.evaluation.runner",
    "SUITES": "jenkins_env.evaluation.suite",
    "Suite": "jenkins_env.evaluation.suite",
    "Task": "jenkins_env.evaluation.suite",
    "get_suite": "jenkins_env.evaluation.suite",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'jenkins_env.evaluation' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
