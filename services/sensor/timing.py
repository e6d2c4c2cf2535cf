"""Board time onto host time, and the measured sample rate; pure, fed with timestamps.

The board stamps each sample with ``millis()``: a steady clock, but with its own origin, a
wrap-around every 2^32 ms (49.7 days) and a restart at 0 when the board resets. Host arrival
times are the truth for the origin but carry USB and scheduling jitter. So the mapping keeps
``offset = arrival - board_time`` at its lowest recent value (the least-delayed line is the
best estimate) over a sliding window, so a board clock that runs slow or fast is followed
within one window, and starts afresh on a reset.

The host time it gives is strictly increasing, whatever the board does. Board time going
forward, by any amount, is safe (the offset falls with it). Board time going back is one of:
a wrap-around (the short way forward across 2^32); a reset (back by more than
``RESET_JUMP_S``, or ``RESET_RUN`` lines in a row behind the last one but in order among
themselves: a reset within a second of boot whose header was lost), which re-anchors on the
host clock; or an old line (or a repeated one, the same ms), which is refused (``to_host``
returns None). What is left — a new least offset lowering t by more than the time since the
last line, as when two lines are read in one chunk — is clamped just after the last time.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

WRAP_MS = 2**32
RESET_JUMP_S = 1.0  # board time going back more than this (and not a wrap) is a reset
RESET_RUN = 3  # this many lines in a row behind the last one, each after the other: a reset
OFFSET_WINDOW_S = 2.0  # the least-delayed line in this window sets the offset
MIN_STEP_S = 1e-6  # the least step between two host times (float64 resolves 2.4e-7 s at 1.7e9)


@dataclass
class BoardClock:
    """Maps board milliseconds to host seconds; strictly increasing across wraps, resets and
    old lines."""

    offset: float | None = None
    last_ms: int | None = None
    wraps: int = 0
    resets: int = 0
    last_t: float | None = None  # the last host time given; survives resets
    window: deque[tuple[float, float]] = field(default_factory=deque)  # (arrival, candidate)
    _behind: int = 0  # lines refused in a row, each after the one before
    _behind_last: int | None = None

    def reset(self) -> None:
        """The board restarted (a header arrived): forget the old origin."""
        if self.offset is not None:
            self.resets += 1
        self.offset = None
        self.last_ms = None
        self.wraps = 0
        self.window.clear()
        self._behind, self._behind_last = 0, None

    def to_host(self, ms: int, arrival: float) -> float | None:
        """Host time of a line stamped ``ms`` read at ``arrival``; None for an old line."""
        if self.last_ms is not None and not self._forward(ms, self.last_ms):
            return None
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
        t = board_s + self.offset
        if self.last_t is not None and t < self.last_t + MIN_STEP_S:
            t = self.last_t + MIN_STEP_S
        self.last_t = t
        return t

    def _forward(self, ms: int, last_ms: int) -> bool:
        """Classify a step back or forth from ``last_ms``: a wrap is counted, a reset done, an
        old line refused (False)."""
        step = (ms - last_ms + WRAP_MS // 2) % WRAP_MS - WRAP_MS // 2  # the short way round
        if step > 0:
            if ms < last_ms:
                self.wraps += 1
            self._behind, self._behind_last = 0, None
            return True
        if -step / 1000.0 > RESET_JUMP_S:
            self.reset()
            return True
        prev = self._behind_last
        if prev is not None and not 0 < (ms - prev) % WRAP_MS <= RESET_JUMP_S * 1000:
            self._behind = 0  # not in order with the refused lines before it
        self._behind += 1
        self._behind_last = ms
        if self._behind < RESET_RUN:
            return False
        self.reset()
        return True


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

    def span(self, now: float) -> float:
        """How long the measurement covers: a short one over-reads lines read in one chunk."""
        self._trim(now)
        return now - self.times[0] if self.times else 0.0

    def _trim(self, now: float) -> None:
        while self.times and self.times[0] < now - self.window_s:
            self.times.popleft()
