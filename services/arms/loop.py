"""A fixed-rate loop on an injectable clock, with its own period-jitter figures.

Deadlines are absolute (start + k·period), so a late tick does not push every later one back;
a tick later than a whole period is counted as an overrun and the schedule moves on.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

import numpy as np

SWITCH_INTERVAL_S = 0.0005
"""How long another Python thread may keep the interpreter before the woken loop gets it
(Python's default is 5 ms, half a control period)."""


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic clock."""
        ...

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        """Return at ``deadline`` or as soon as ``stop`` is set."""
        ...


class MonotonicClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        delay = deadline - time.monotonic()
        if delay > 0:
            stop.wait(delay)


class FixedRateLoop:
    """Calls ``tick(now)`` every ``period_s`` until stopped; notes each period's length."""

    def __init__(
        self, period_s: float, tick: Callable[[float], None], clock: Clock, keep: int = 1000
    ) -> None:
        self.period_s = period_s
        self.tick = tick
        self.clock = clock
        self.periods: deque[float] = deque(maxlen=keep)
        self.ticks = 0
        self.overruns = 0

    def run(self, stop: threading.Event) -> None:
        gc.freeze()  # what exists at start never needs collecting: shorter collector pauses
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        deadline = self.clock.now()
        last: float | None = None
        while not stop.is_set():
            self.clock.sleep_until(deadline, stop)
            if stop.is_set():
                break
            now = self.clock.now()
            if last is not None:
                self.periods.append(now - last)
            last = now
            self.tick(now)
            self.ticks += 1
            deadline += self.period_s
            if self.clock.now() - deadline > self.period_s:
                self.overruns += 1
                deadline = self.clock.now()

    def jitter_ms(self) -> dict[str, float]:
        """p50 and p99 of |period - nominal| over the last ``keep`` periods, milliseconds."""
        if not self.periods:
            return {}
        dev = np.abs(np.asarray(self.periods) - self.period_s) * 1e3
        return {
            "loop_jitter_p50_ms": round(float(np.percentile(dev, 50)), 3),
            "loop_jitter_p99_ms": round(float(np.percentile(dev, 99)), 3),
        }
