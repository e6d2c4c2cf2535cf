"""Board time onto host time, and the measured sample rate; pure, fed with timestamps.

The board stamps each sample with ``millis()``: a steady clock, but with its own origin, a
wrap-around every 2^32 ms (49.7 days) and a restart at 0 when the board resets. Host arrival
times are the truth for the origin but carry USB and scheduling jitter. So the mapping keeps
``offset = arrival - board_time`` at its lowest recent value (the least-delayed line is the
best estimate) over a sliding window, so a board clock that runs slow or fast is followed
within one window, and starts afresh on a reset.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

WRAP_MS = 2**32
RESET_JUMP_S = 1.0  # board time going back more than this (and not a wrap) is a reset
OFFSET_WINDOW_S = 2.0  # the least-delayed line in this window sets the offset


@dataclass
class BoardClock:
    """Maps board milliseconds to host seconds; monotonic across wraps, re-anchored on reset."""

    offset: float | None = None
    last_ms: int | None = None
    wraps: int = 0
    resets: int = 0
    window: deque[tuple[float, float]] = field(default_factory=deque)  # (arrival, candidate)

    def reset(self) -> None:
        """The board restarted (a header arrived): forget the old origin."""
        if self.offset is not None:
            self.resets += 1
        self.offset = None
        self.last_ms = None
        self.wraps = 0
        self.window.clear()

    def to_host(self, ms: int, arrival: float) -> float:
        if self.last_ms is not None and ms < self.last_ms:
            if self.last_ms - ms > WRAP_MS // 2:
                self.wraps += 1
            elif (self.last_ms - ms) / 1000.0 > RESET_JUMP_S:
                self.reset()
        board_s = (ms + self.wraps * WRAP_MS) / 1000.0
        candidate = arrival - board_s
        # a monotonic deque: its front is always the smallest candidate in the window
        while self.window and self.window[-1][1] >= candidate:
            self.window.pop()
        self.window.append((arrival, candidate))
        while self.window[0][0] < arrival - OFFSET_WINDOW_S:
            self.window.popleft()
        self.offset = self.window[0][1]
        self.last_ms = ms
        return board_s + self.offset


@dataclass
class RateMeter:
    """Samples per second over a sliding window of host arrival times."""

    window_s: float = 2.0
    times: deque[float] = field(default_factory=deque)

    def add(self, t: float) -> None:
        self.times.append(t)
        self._trim(t)

    def rate(self, now: float) -> float:
        self._trim(now)
        if len(self.times) < 2:
            return 0.0
        span = max(now - self.times[0], self.times[-1] - self.times[0])
        return (len(self.times) - 1) / span if span > 0 else 0.0

    def _trim(self, now: float) -> None:
        while self.times and self.times[0] < now - self.window_s:
            self.times.popleft()
