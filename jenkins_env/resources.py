"""Where the files shipped inside the package live (MJCF, weights), in a checkout or a wheel."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path


def asset_path(name: str = "scene.xml") -> Path:
    """Path of a file in ``assets/koch_v1_1/`` (e.g. ``follower.xml``)."""
    path = Path(str(files("jenkins_env.assets") / "koch_v1_1" / name))
    if not path.is_file():
        valid = sorted(p.name for p in path.parent.glob("*.xml"))
        raise FileNotFoundError(f"no asset {name!r} in {path.parent}; valid: {', '.join(valid)}")
    return path


def model_path(name: str) -> Path:
    """Folder of a shipped checkpoint in ``models/`` (``decoder``, ``encoder``, ...)."""
    return Path(str(files("jenkins_env.models") / name))


def cache_dir() -> Path:
    """Writable cache (``$JENKINS_ENV_CACHE`` or ``~/.cache/jenkins_env``) for generated data."""
    path = Path(os.environ.get("JENKINS_ENV_CACHE", Path.home() / ".cache" / "jenkins_env"))
    path.mkdir(parents=True, exist_ok=True)
    return path
