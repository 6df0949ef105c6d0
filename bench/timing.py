"""Per-call timing of bound methods, shared by the benchmarks that split a step by stage."""

from __future__ import annotations

import time


class StageTimer:
    """Wraps bound methods so that every call's wall time (s) is kept under a stage name."""

    def __init__(self, stages):
        self.samples: dict[str, list[float]] = {name: [] for name in stages}

    def wrap(self, owner, method: str, stage: str) -> None:
        inner = getattr(owner, method)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.samples[stage].append(time.perf_counter() - start)

        setattr(owner, method, timed)

    def total(self, stage: str) -> float:
        """All time spent in ``stage`` (s)."""
        return float(sum(self.samples[stage]))
