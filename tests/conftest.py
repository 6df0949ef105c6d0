"""Shared test set-up: one thread, headless rendering, small generated data files."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_nwb(tmp_path_factory):
    """A small synthetic session (40 trials, 24 units) in the DANDI 000070 layout."""
    from jenkins_env.data import synthesize_session

    path = tmp_path_factory.mktemp("data") / "tiny.nwb"
    return synthesize_session(path, n_trials=40, n_units=24, seed=0)
