"""Safety and timing for the hardware loop: the 20 ms tick clock, a watchdog, calibration guard.

``TickClock`` paces a loop at one tick per ``BIN_S`` and keeps its timing statistics.
``Watchdog`` runs on its own thread, asleep until a feed would be overdue: when the loop
has not fed it for ``period + margin`` seconds (the loop stalled: a slow decoder, a hung
call), it calls ``on_trip`` once, which the arm uses to hold position (goal := present).
``require_calibration`` refuses motion before a calibration is loaded.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from jenkins_env.constants import BIN_S
from jenkins_env.errors import JenkinsError


class NotCalibratedError(JenkinsError, RuntimeError):
    """Motion was requested before a calibration was loaded."""


def require_calibration(calibration, arm: str = "follower") -> None:
    """Raise ``NotCalibratedError`` unless ``calibration`` is loaded."""
    if calibration is None:
        raise NotCalibratedError(
            f"the {arm} arm has no calibration loaded, so it will not move: run "
            f"`jenkins calibrate --port PORT --arm {arm}` and pass the JSON file it writes"
        )


class TickClock:
    """Paces a loop at ``period_s`` and records each tick's work time and period.

    ``wait()`` sleeps until the next deadline. A tick whose work overran the deadline is
    missed, and the schedule restarts from now (no burst of catch-up ticks).
    """

    def __init__(self, period_s: float = BIN_S):
        if period_s <= 0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.period_s = float(period_s)
        self.work_s: list[float] = []
        self.periods_s: list[float] = []
        self._tick_start: float | None = None
        self._deadline: float | None = None

    def start(self) -> None:
        """Begin the first tick now."""
        self._tick_start = time.perf_counter()
        self._deadline = self._tick_start + self.period_s

    def wait(self) -> float:
        """End the current tick: sleep to its deadline; return how late it was (s, >= 0)."""
        if self._deadline is None:
            self.start()
        now = time.perf_counter()
        self.work_s.append(now - self._tick_start)
        late = max(0.0, now - self._deadline)
        if late > 0:
            self._deadline = now
        else:
            _sleep_until(self._deadline)
        end = time.perf_counter()
        self.periods_s.append(end - self._tick_start)
        self._tick_start = end
        self._deadline += self.period_s
        return late

    def stats(self, first: int = 0) -> dict[str, float | int]:
        """Ticks, missed ticks, and median / 99th percentile of work time and period (ms).

        ``first`` skips the ticks before it (e.g. a reset before the loop proper).
        """
        work = np.asarray(self.work_s[first:]) * 1e3
        period = np.asarray(self.periods_s[first:]) * 1e3
        if work.size == 0:
            return {"ticks": 0, "missed_ticks": 0}
        budget = self.period_s * 1e3
        return {
            "ticks": int(work.size),
            "missed_ticks": int(np.sum(work > budget)),
            "budget_ms": budget,
            "work_median_ms": float(np.median(work)),
            "work_p99_ms": float(np.percentile(work, 99)),
            "period_median_ms": float(np.median(period)),
            "period_p99_ms": float(np.percentile(period, 99)),
        }


def _sleep_until(deadline: float) -> None:
    # sleep() overshoots by up to a scheduler slice; spin the last half millisecond.
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            return
        time.sleep(remaining - 5e-4 if remaining > 1e-3 else 0)


class Watchdog:
    """Calls ``on_trip`` once when not fed for ``period_s + margin_s``; re-arms on feed.

    ``trips`` counts the trips; an exception in ``on_trip`` is kept in ``error`` (the loop
    sees it on its next call) rather than killing the thread.
    """

    def __init__(
        self, on_trip: Callable[[], None], period_s: float = BIN_S, margin_s: float = 0.03
    ):
        if margin_s < 0:
            raise ValueError(f"margin_s must be >= 0, got {margin_s}")
        self.on_trip = on_trip
        self.timeout_s = float(period_s) + float(margin_s)
        self.trips = 0
        self.error: BaseException | None = None
        self._tripped = threading.Event()
        self._last_feed = time.perf_counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def tripped(self) -> bool:
        """Whether it tripped since the last feed."""
        return self._tripped.is_set()

    def start(self) -> None:
        if self.running:
            return
        self._last_feed = time.perf_counter()
        self._stop.clear()
        self._thread = threading.Thread(target=self._watch, name="jenkins-watchdog", daemon=True)
        self._thread.start()

    def feed(self) -> None:
        self._last_feed = time.perf_counter()
        self._tripped.clear()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop watching; waits up to ``timeout_s`` for a hold that is being sent to finish."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._thread = None

    def _watch(self) -> None:
        # Asleep until the moment a missed feed would trip it (re-armed by the feeds that
        # came meanwhile), not polling: a fed watchdog wakes about once per timeout.
        poll = max(0.002, self.timeout_s / 10)
        while True:
            delay = poll
            if not self._tripped.is_set():
                delay = self._last_feed + self.timeout_s - time.perf_counter()
            if delay > 0:
                if self._stop.wait(delay):
                    return
                continue
            self._tripped.set()
            try:
                self.on_trip()
            except Exception as exc:  # noqa: BLE001 - reported to the loop, never lost
                self.error = exc
            self.trips += 1
