"""Rates, jitter and sequence gaps of message streams, for ``bus hz`` and ``bus keys``.

Pure: arrival times (seconds, any monotonic clock) and sequence numbers in, figures out; no
bus and no clock here, so every figure is tested on made-up streams.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter, deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Intervals:
    """The spacing of the messages in a window: rate, mean, jitter (std), extremes (s)."""

    count: int  # messages in the window
    rate_hz: float
    mean_s: float
    std_s: float
    min_s: float
    max_s: float


def intervals(arrivals: Sequence[float]) -> Intervals | None:
    """Figures for arrival times in order; None with fewer than two (no interval yet).

    The rate is 1 / mean interval (as ``ros2 topic hz``); the jitter is the population
    standard deviation of the intervals.
    """
    if len(arrivals) < 2:
        return None
    gaps = [b - a for a, b in itertools.pairwise(arrivals)]
    mean = sum(gaps) / len(gaps)
    std = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps))
    rate = 1.0 / mean if mean > 0 else math.inf
    return Intervals(len(arrivals), rate, mean, std, min(gaps), max(gaps))


@dataclass
class SeqGaps:
    """Gaps in one publisher's sequence numbers on one key.

    ``gaps`` counts the places where numbers were skipped and ``missing`` the numbers skipped;
    ``back`` counts numbers not above the previous one (a repeat, a reordering, or a publisher
    that restarted and counts from the start again), which start the count afresh.
    """

    last: int | None = None
    gaps: int = 0
    missing: int = 0
    back: int = 0

    def add(self, seq: int) -> None:
        if self.last is not None:
            if seq <= self.last:
                self.back += 1
            elif seq > self.last + 1:
                self.gaps += 1
                self.missing += seq - self.last - 1
        self.last = seq


@dataclass
class Stream:
    """One key's sliding window of the last ``window`` arrivals, and its sequence gaps."""

    window: int
    arrivals: deque[float] = field(init=False)
    seq: SeqGaps = field(default_factory=SeqGaps)
    total: int = 0
    new: int = 0  # arrivals since the last ``take_new()``

    def __post_init__(self) -> None:
        if self.window < 2:
            raise ValueError("a window needs at least two messages to have an interval")
        self.arrivals = deque(maxlen=self.window)

    def add(self, arrival: float, seq: int | None) -> None:
        self.arrivals.append(arrival)
        self.total += 1
        self.new += 1
        if seq is not None:
            self.seq.add(seq)

    def stats(self) -> Intervals | None:
        return intervals(list(self.arrivals))

    def take_new(self) -> int:
        """How many arrived since the last call (a stream that went quiet shows 0)."""
        new, self.new = self.new, 0
        return new


@dataclass
class KeyTally:
    """What one key carried during an observation window (``bus keys``)."""

    count: int = 0
    kinds: Counter[str] = field(default_factory=Counter)  # from the payloads
    encodings: Counter[str] = field(default_factory=Counter)  # as the samples were marked
    senders: set[str] = field(default_factory=set)  # from sender/service fields, where present

    def add(self, kind: str, encoding: str, senders: Iterable[str] = ()) -> None:
        self.count += 1
        self.kinds[kind] += 1
        self.encodings[encoding] += 1
        self.senders.update(senders)

    def rate_hz(self, window_s: float) -> float:
        """Messages per second over the whole window (an on-event key shows its average)."""
        return self.count / window_s if window_s > 0 else 0.0
