"""Exceptions with messages that say what is wrong and what to do."""

from __future__ import annotations

from collections.abc import Iterable


class JenkinsError(Exception):
    """Base class of the errors jenkins-env raises on purpose."""


class CheckpointError(JenkinsError, ValueError):
    """A checkpoint is missing, malformed, or does not match the data or env it is used with."""


class DataError(JenkinsError, ValueError):
    """A neural-data file is not usable (not NWB, or missing a required part)."""


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> KeyError:
    """A ``KeyError`` for an unknown name whose message lists the valid names."""
    names = ", ".join(sorted(valid))
    return KeyError(f"unknown {kind} {name!r}; valid {kind}s: {names}")
