"""The live perception of one chest stream, without I/O: samples in, contact and windows out.

Samples are first placed on the model's time grid by their own timestamps (resample.py), so
every count below is a span of time (one grid sample = 1/45 s at the paper's rate): a board
at 30, 45 or 90 Hz gives the same windows within the resampling's tolerance.

Contact is the paper's rule made robust: the hug starts when pressure rises from its initial
(resting) value and ends when it falls back to it. The resting value is tracked while nobody
touches the chamber (weather and temperature move it slowly), and both edges need the
pressure to stay past their threshold for a few samples (hysteresis), so sensor noise and a
breath do not toggle contact. After contact the first 150 samples give the baseline (their
median, as in the paper); from then on the latest W samples, baseline-subtracted, are handed
out every ``step`` samples for classification, the first at once (the baseline samples are
the first window), so the robot hears from perception as soon as the baseline is taken.
Sequence gaps are marked on the windows that contain them, never silently bridged; a long gap
restarts the window. Hands that leave and come back within ``rejoin_s`` (a re-grip) continue
the same hug: its baseline and window are kept, so estimates resume at once.

Two options beyond the paper (pipeline.py names the sets):

- ``mic_floor_samples``: the microphone's reference is not the baseline's median, which
  ambient noise inside the baseline inflates for the whole hug, but the room's floor tracked
  through the hug by minimum statistics (Martin, 2001, "Noise power spectral density
  estimation based on optimal smoothing and minimum statistics"): the minimum of the lightly
  smoothed level over the last ``mic_floor_samples``. Hands leave silences between strokes and
  pats shorter than that span, so gestures stay above the floor, while a room that gets loud
  (construction) raises it within the span and quiet returns it.
- ``scale_ref_pa``: pressure is expressed relative to the person's own contact pressure (the
  baseline above the resting chamber), times ``scale_ref_pa``, so a light presser's squeeze
  is as large, relative to their hands resting, as anyone's; the contact pressure itself is
  still given to the model as a context feature.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from services.perception.resample import GridSample, Resampler

REST_REFRESH = 9  # samples between recomputations of the resting median (it moves slowly)
SCALE_RANGE = (0.3, 5.0)  # per-person pressure scale, clamped: contact can be misread
CONTEXT_NAMES = ("contact_pa", "mic_floor")


@dataclass(frozen=True)
class StreamSettings:
    window: int = 50
    step: int = 10  # classify every 10 samples: about 4.5 Hz at 45 Hz
    baseline_samples: int = 150
    on_pa: float = 12.0  # above resting: a light presser's hands still raise ~25 Pa
    off_pa: float = 6.0
    on_samples: int = 3
    off_samples: int = 9  # 0.2 s below: a real release, not a pat's rebound
    rest_samples: int = 45  # resting value = median of the last second without contact
    max_gap: int = 5  # a longer gap in seq restarts the window
    rate_hz: float = 45.0  # the grid: the rate the model was trained at
    max_gap_s: float = 0.15  # no sample for longer: the grid and the window restart
    mic_floor_samples: int = 0  # 0: the paper's baseline median; else minimum statistics
    mic_smooth: int = 3
    scale_ref_pa: float = 0.0  # 0: pressure in pascal; else relative to the person's contact
    context: tuple[str, ...] = ()
    rejoin_s: float = 1.0  # hands back within this: the same hug (a re-grip), baseline kept

    def __post_init__(self) -> None:
        unknown = [c for c in self.context if c not in CONTEXT_NAMES]
        if unknown:
            raise ValueError(f"unknown context features {unknown}; known: {CONTEXT_NAMES}")


@dataclass(frozen=True)
class Contact:
    on: bool
    t: float
    baseline_pa: float | None = None
    baseline_mic: float | None = None


@dataclass(frozen=True)
class Window:
    t: float
    end_seq: int
    samples: NDArray[np.float64]  # (W, 2) pressure and mic minus their references
    gap: bool
    context: tuple[float, ...] = ()  # the settings' context features, in their order


Output = Contact | Window


@dataclass
class _Floor:
    """Running minimum of the smoothed mic level over a span (a monotonic queue: O(1))."""

    span: int
    smooth: int
    recent: deque[float] = field(default_factory=deque)
    minima: deque[tuple[int, float]] = field(default_factory=deque)
    count: int = 0

    def add(self, mic: float) -> float:
        self.recent.append(mic)
        if len(self.recent) > self.smooth:
            self.recent.popleft()
        level = sum(self.recent) / len(self.recent)
        while self.minima and self.minima[-1][1] >= level:
            self.minima.pop()
        self.minima.append((self.count, level))
        while self.minima[0][0] <= self.count - self.span:
            self.minima.popleft()
        self.count += 1
        return self.minima[0][1]


@dataclass(frozen=True)
class _Left:
    """What a hug leaves behind when the hands come off, kept for ``rejoin_s``."""

    t: float
    baseline: tuple[float, float]
    scale: float
    floor: _Floor | None
    mic_floor: float
    window: deque[tuple[float, float, bool]]


@dataclass
class ChestStream:
    settings: StreamSettings = field(default_factory=StreamSettings)
    rest: deque[float] = field(default_factory=deque)
    resting: float | None = None  # median of ``rest``, refreshed every few samples
    rest_age: int = 0
    in_contact: bool = False
    edge_count: int = 0
    baseline_buf: list[tuple[float, float, float]] = field(default_factory=list)
    baseline: tuple[float, float] | None = None
    scale: float = 1.0
    floor: _Floor | None = None
    mic_floor: float = 0.0
    window: deque[tuple[float, float, bool]] = field(default_factory=deque)
    since_output: int = 0
    last_seq: int | None = None
    gaps: int = 0
    missing: int = 0
    refused: int = 0  # windows withheld because the board's rate is unusable
    rejoined: int = 0  # contacts that came back within ``rejoin_s``: re-grips
    left: _Left | None = None  # the last hug's state, while the hands may still come back
    grid: Resampler = field(init=False)

    def __post_init__(self) -> None:
        self.grid = Resampler(self.settings.rate_hz, self.settings.max_gap_s)

    def rate_problem(self) -> str | None:
        return self.grid.rate_problem()

    def feed(self, seq: int, t: float, pressure_pa: float, mic: float) -> list[Output]:
        gap = self._note_seq(seq)
        out: list[Output] = []
        for g in self.grid.feed(t, pressure_pa, mic):
            self._grid_sample(seq, g, gap, out)
        return out

    def _grid_sample(self, seq: int, g: GridSample, gap: bool, out: list[Output]) -> None:
        s = self.settings
        pressure_pa, mic, t = g.pressure_pa, g.mic, g.t
        if not self.in_contact:
            resting = self.resting if self.resting is not None else pressure_pa
            if pressure_pa > resting + s.on_pa:
                self.edge_count += 1
                if self.edge_count >= s.on_samples:
                    self._start(t, out)
            else:
                self.edge_count = 0
                self.rest.append(pressure_pa)
                while len(self.rest) > s.rest_samples:
                    self.rest.popleft()
                self.rest_age += 1
                if self.resting is None or self.rest_age >= REST_REFRESH:
                    self.resting = float(np.median(self.rest))
                    self.rest_age = 0
            return
        resting = self.resting if self.resting is not None else pressure_pa
        if pressure_pa < resting + s.off_pa:
            self.edge_count += 1
            if self.edge_count >= s.off_samples:
                self._end(t, out)
                return
        else:
            self.edge_count = 0
        if self.floor is not None:
            self.mic_floor = self.floor.add(mic)
        if self.baseline is None:
            self.baseline_buf.append((pressure_pa, mic, self.mic_floor))
            if len(self.baseline_buf) >= s.baseline_samples:
                self._take_baseline(seq, t, gap, out)
            return
        if g.restart or (gap and self.missing > s.max_gap):
            self.window.clear()
        self.window.append(self._reading(pressure_pa, mic, self.mic_floor, gap))
        while len(self.window) > s.window:
            self.window.popleft()
        self.since_output += 1
        if len(self.window) == s.window and self.since_output >= s.step:
            self.since_output = 0
            self._emit(t, seq, out)

    def _reading(
        self, pressure_pa: float, mic: float, floor: float, gap: bool
    ) -> tuple[float, float, bool]:
        assert self.baseline is not None
        p = (pressure_pa - self.baseline[0]) * self.scale
        reference = floor if self.floor is not None else self.baseline[1]
        return (p, mic - reference, gap)

    def _take_baseline(self, seq: int, t: float, gap: bool, out: list[Output]) -> None:
        s = self.settings
        buf = np.asarray(self.baseline_buf)
        p, m = np.median(buf[:, :2], axis=0)
        self.baseline = (float(p), float(m))
        if s.scale_ref_pa > 0:
            contact = max(self.baseline[0] - (self.resting or self.baseline[0]), 1.0)
            self.scale = float(np.clip(s.scale_ref_pa / contact, *SCALE_RANGE))
        out.append(Contact(True, t, self.baseline[0], self.baseline[1]))
        # the latest W samples are already here: classify at once, not W samples later
        for bp, bm, floor in buf[-s.window :]:
            self.window.append(self._reading(bp, bm, floor, False))
        if len(self.window) == s.window:
            self._emit(t, seq, out, gap)

    def _emit(self, t: float, seq: int, out: list[Output], gap: bool | None = None) -> None:
        if self.grid.rate_problem() is not None:
            self.refused += 1
            return
        arr = np.asarray(self.window, dtype=np.float64)
        flagged = bool(arr[:, 2].any()) if gap is None else gap
        out.append(Window(t, seq, arr[:, :2], flagged, self._context()))

    def _context(self) -> tuple[float, ...]:
        values = {
            "contact_pa": (self.baseline[0] - (self.resting or self.baseline[0]))
            if self.baseline is not None
            else 0.0,
            "mic_floor": self.mic_floor,
        }
        return tuple(values[name] for name in self.settings.context)

    def _note_seq(self, seq: int) -> bool:
        gap = self.last_seq is not None and seq != self.last_seq + 1
        if gap and self.last_seq is not None:
            self.gaps += 1
            self.missing = max(0, seq - self.last_seq - 1)
        self.last_seq = seq
        return gap

    def _start(self, t: float, out: list[Output]) -> None:
        self.in_contact = True
        self.edge_count = 0
        left, self.left = self.left, None
        if left is not None and t - left.t <= self.settings.rejoin_s and left.baseline:
            # A re-grip: the hug goes on. Taking a new baseline would leave the robot without
            # a word from perception for 150 samples, which its staleness rule reads as a
            # dead perception and releases: the accidental release on re-grip (paper §6).
            self.rejoined += 1
            self.baseline, self.scale, self.floor = left.baseline, left.scale, left.floor
            self.mic_floor = left.mic_floor
            self.window = left.window
            self.since_output = self.settings.step  # classify at the next sample
            out.append(Contact(True, t, left.baseline[0], left.baseline[1]))
            return
        self.baseline = None
        self.baseline_buf = []
        self.scale = 1.0
        s = self.settings
        self.floor = _Floor(s.mic_floor_samples, s.mic_smooth) if s.mic_floor_samples else None
        self.mic_floor = 0.0
        self.window.clear()
        self.since_output = 0
        out.append(Contact(True, t))

    def _end(self, t: float, out: list[Output]) -> None:
        self.in_contact = False
        self.edge_count = 0
        if self.baseline is not None:
            self.left = _Left(t, self.baseline, self.scale, self.floor, self.mic_floor, self.window)
        self.baseline = None
        self.window = deque()
        out.append(Contact(False, t))
