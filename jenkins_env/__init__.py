"""jenkins-env: a Gymnasium environment for BCI decoder research after Project Jenkins.

Importing the package registers the environments (``JenkinsReach-v0``, ``JenkinsTrack-v0``).
"""

from __future__ import annotations

__version__ = "0.1.0"

import jenkins_env.envs.registration  # noqa: E402, F401  (registers the envs with gymnasium)
