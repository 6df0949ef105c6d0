"""Neural data: the DANDI 000070 reader, the Jenkins-like synthetic generator, splits.

``read_session(path)`` bins an NWB session into a :class:`Session`;
``synthesize_session(path, n_trials=, n_units=, seed=)`` writes a synthetic one in the same
layout; ``default_session_path()`` is the embedded default (generated once into the cache);
``write_session(path, ...)`` writes any session (spikes, trials, positions) in that layout;
``split_session(session)`` is the chronological train / val / test split.
"""

from jenkins_env.data.reader import read_session
from jenkins_env.data.session import NO_EVENT, Session, Trials
from jenkins_env.data.splits import split_session
from jenkins_env.data.synth_nwb import default_session_path, synthesize_session
from jenkins_env.data.writer import write_session

__all__ = [
    "NO_EVENT",
    "Session",
    "Trials",
    "default_session_path",
    "read_session",
    "split_session",
    "synthesize_session",
    "write_session",
]
