"""Chest samples onto the model's time grid, so windows and baselines are spans of time.

The paper counts in samples at the board's 45 Hz; its pilot lesson (G9) was a board that
silently sent half as many, and the robot felt random. Here every sample is placed by its own
timestamp on a grid of ``rate_hz`` (the rate the model was trained at) starting at the first
sample: pressure is interpolated linearly at each grid time, and the microphone, a
peak-to-peak level over the sample interval, takes the largest level of the raw samples that
fell in the grid interval (a pat heard in one 11 ms sample of a 90 Hz board stays a pat at
45 Hz); an interval with no raw sample (a slower board) interpolates it. A board at 45 Hz gives
back its own samples to within its timing jitter.

A stretch without samples longer than ``max_gap_s`` is not bridged: the grid restarts at the
next sample and the caller is told (``Resampled.restart``). The board's rate is estimated from
the timestamps (the median interval of the last second of samples) so the service can say,
loudly, when it is resampling and refuse a board that is far from the model's rate.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

MIN_RATIO = 0.6
"""A board slower than 0.6 x the model's rate would need more than interpolation can honestly
give (a 45 Hz model on a 25 Hz board sees rubs it cannot hear): its windows are refused."""
MAX_RATIO = 4.0
"""Faster than 4 x: plausible for no board we know; a clock or units problem, refused."""
TIME_EPS_S = 1e-9
"""A grid time this close after a sample's time counts as that sample's (float rounding)."""
RATE_TOLERANCE = 0.1
"""Within 10 % of the model's rate the board counts as running at it (no resampling note)."""


@dataclass(frozen=True)
class GridSample:
    t: float
    pressure_pa: float
    mic: float
    restart: bool = False  # the first grid sample after a gap: windows must not span it


@dataclass
class Resampler:
    rate_hz: float = 45.0
    max_gap_s: float = 0.15
    origin: float | None = None  # time of grid sample 0 (the first sample, or after a gap)
    index: int = 0  # the next grid sample's index from ``origin``
    last: tuple[float, float, float] | None = None
    mic_peak: float | None = None  # largest mic of the raw samples since the last grid sample
    intervals: deque[float] = field(default_factory=lambda: deque(maxlen=45))
    dropped: int = 0  # samples at or before the previous one's time: not placed
    restart_pending: bool = True

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    def board_rate(self) -> float | None:
        """The board's rate from the median interval of recent samples; None until known."""
        if len(self.intervals) < 10:
            return None
        return 1.0 / float(np.median(self.intervals))

    def rate_problem(self) -> str | None:
        """Why this board's windows must be refused, or None while its rate is usable."""
        rate = self.board_rate()
        if rate is None or MIN_RATIO * self.rate_hz <= rate <= MAX_RATIO * self.rate_hz:
            return None
        return (
            f"the chest board sends {rate:.1f} Hz, too far from the model's {self.rate_hz:g} Hz "
            f"to resample (accepted {MIN_RATIO * self.rate_hz:g}-{MAX_RATIO * self.rate_hz:g} Hz)"
        )

    def resampling(self) -> bool:
        rate = self.board_rate()
        return rate is not None and abs(rate / self.rate_hz - 1.0) > RATE_TOLERANCE

    def feed(self, t: float, pressure_pa: float, mic: float) -> list[GridSample]:
        """One raw sample in; the grid samples it completes out (0, 1 or more).

        A grid sample is made when the first raw sample at or after its time arrives. Its
        microphone level is the largest of the raw samples since the previous grid sample,
        with this one when it lies less than half a grid step after the grid time (a 45 Hz
        board's own sample, a little late by its loop jitter); with none, it is interpolated.
        """
        if self.last is not None and t <= self.last[0]:
            self.dropped += 1
            return []
        if self.last is not None:
            self.intervals.append(t - self.last[0])
            if t - self.last[0] > self.max_gap_s:
                self.origin, self.mic_peak, self.restart_pending = None, None, True
        if self.origin is None or self.last is None:
            self.origin, self.index = t, 0
            self.last = (t, pressure_pa, mic)
            return [self._emit(t, pressure_pa, mic)]
        t0, p0, m0 = self.last
        out: list[GridSample] = []
        used = False
        while (g := self.origin + self.index * self.dt) <= t + TIME_EPS_S:
            frac = min((g - t0) / (t - t0), 1.0)
            pressure = p0 + frac * (pressure_pa - p0)
            if t - g < 0.5 * self.dt:
                level = mic if self.mic_peak is None else max(self.mic_peak, mic)
                used = True
            elif self.mic_peak is not None:
                level = self.mic_peak
            else:
                level = m0 + frac * (mic - m0)
            out.append(self._emit(g, pressure, level))
            self.mic_peak = None
        if not used:
            self.mic_peak = mic if self.mic_peak is None else max(self.mic_peak, mic)
        self.last = (t, pressure_pa, mic)
        return out

    def _emit(self, g: float, pressure: float, mic: float) -> GridSample:
        self.index += 1
        restart, self.restart_pending = self.restart_pending, False
        return GridSample(g, pressure, mic, restart)
