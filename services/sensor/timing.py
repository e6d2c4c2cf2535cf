"""Board time onto host time, and the measured sample rate; pure, fed with timestamps.

The board stamps each sample with ``millis()``: a steady clock, but with its own origin, a
wrap-around every 2^32 ms (49.7 days) and a restart at 0 when the board resets. Host arrival
times are the truth for the origin but carry USB and scheduling jitter. So the mapping keeps
``offset = arrival - board_time`` at its lowest recent value (the least-delayed line is the
best estimate), lets it creep up slowly so a board crystal running slow is followed, and starts
afresh on a reset.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

WRAP_MS = 2**32
RESET_JUMP_S = 1.0  # board time going back more than this (and not a wrap) is a reset
DRIFT_FOLLOW = 1e-3  # seconds per second the offset may creep up (1000 ppm, far above a crystal)


@dataclass
class BoardClock:
    """Maps board milliseconds to host seconds; monotonic across wraps, re-anchored on reset."""

    offset: float | None = None
    last_ms: int | None = None
    wraps: int = 0
    last_arrival: float = 0.0
    resets: int = 0

    def reset(self) -> None:
        """The board restarted (a header arrived): forget the old origin."""
        if self.offset is not None:
            self.resets += 1
        self.offset = None
        self.last_ms = None
        self.wraps = 0

    def to_host(self, ms: int, arrival: float) -> float:
        if self.last_ms is not None and ms < self.last_ms:
            if self.last_ms - ms > WRAP_MS // 2:
                self.wraps += 1
            elif (self.last_ms - ms) / 1000.0 > RESET_JUMP_S:
                self.reset()
        board_s = (ms + self.wraps * WRAP_MS) / 1000.0
        candidate = arrival - board_s
        if self.offset is None:
            self.offset = candidate
        else:
            crept = self.offset + DRIFT_FOLLOW * max(0.0, arrival - self.last_arrival)
            self.offset = min(crept, candidate)
        self.last_ms = ms
        self.last_arrival = arrival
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
