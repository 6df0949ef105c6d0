"""Neural-data benchmarks: synthetic write time, reader time and peak memory per 1000 trials.

Each measurement runs in a fresh Python subprocess so its peak resident memory
(``ru_maxrss``) is its own; ``baseline_rss_mb`` is that process's peak after the imports,
before any work. Figures are scaled to 1000 trials of 192 units; the write rate is also
given as a ratio to the Reacher-v5 anchor (trials written per anchor step).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from jenkins_env.data import read_session, synthesize_session
mode, path, n_trials = sys.argv[1], sys.argv[2], int(sys.argv[3])
baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
start = time.perf_counter()
if mode == "write":
    synthesize_session(path, n_trials=n_trials, n_units=192, seed=0)
else:
    session = read_session(path)
seconds = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"seconds": seconds, "peak_rss_mb": peak, "baseline_rss_mb": baseline}))
"""


def _child(mode: str, path: Path, n_trials: int) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(path), str(n_trials)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(ctx) -> dict:
    n_trials = 100 if ctx.quick else 1000
    per_1000 = 1000.0 / n_trials
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.nwb"
        write = _child("write", path, n_trials)
        size_mb = path.stat().st_size / 1e6
        read = _child("read", path, n_trials)
    return {
        "n_trials_measured": n_trials,
        "n_units": 192,
        "synth_write_s_per_1000_trials": write["seconds"] * per_1000,
        "synth_peak_rss_mb": write["peak_rss_mb"],
        "read_s_per_1000_trials": read["seconds"] * per_1000,
        "read_peak_rss_mb": read["peak_rss_mb"],
        "baseline_rss_mb": read["baseline_rss_mb"],
        "file_mb_per_1000_trials": size_mb * per_1000,
        "synth_trials_per_anchor_step": (n_trials / write["seconds"]) / ctx.anchor_steps_per_s,
    }
