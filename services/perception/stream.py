"""The live perception of one chest stream, without I/O: samples in, contact and windows out.

Contact is the paper's rule made robust: the hug starts when pressure rises from its initial
(resting) value and ends when it falls back to it. The resting value is tracked while nobody
touches the chamber (weather and temperature move it slowly), and both edges need the
pressure to stay past their threshold for a few samples (hysteresis), so sensor noise and a
breath do not toggle contact. After contact the first 150 samples give the baseline (their
median, as in the paper); from then on the latest W samples, baseline-subtracted, are handed
out every ``step`` samples for classification, the first at once (the baseline samples are
the first window), so the robot hears from perception as soon as the baseline is taken.
Sequence gaps are marked on the windows that contain them, never silently bridged; a long gap
restarts the window.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

REST_REFRESH = 9  # samples between recomputations of the resting median (it moves slowly)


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
    samples: NDArray[np.float64]  # (W, 2) pressure and mic minus the baseline
    gap: bool


Output = Contact | Window


@dataclass
class ChestStream:
    settings: StreamSettings = field(default_factory=StreamSettings)
    rest: deque[float] = field(default_factory=deque)
    resting: float | None = None  # median of ``rest``, refreshed every few samples
    rest_age: int = 0
    in_contact: bool = False
    edge_count: int = 0
    baseline_buf: list[tuple[float, float]] = field(default_factory=list)
    baseline: tuple[float, float] | None = None
    window: deque[tuple[float, float, bool]] = field(default_factory=deque)
    since_output: int = 0
    last_seq: int | None = None
    gaps: int = 0
    missing: int = 0

    def feed(self, seq: int, t: float, pressure_pa: float, mic: float) -> list[Output]:
        gap = self._note_seq(seq)
        s = self.settings
        out: list[Output] = []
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
            return out
        resting = self.resting if self.resting is not None else pressure_pa
        if pressure_pa < resting + s.off_pa:
            self.edge_count += 1
            if self.edge_count >= s.off_samples:
                self._end(t, out)
                return out
        else:
            self.edge_count = 0
        if self.baseline is None:
            self.baseline_buf.append((pressure_pa, mic))
            if len(self.baseline_buf) >= s.baseline_samples:
                buf = np.asarray(self.baseline_buf)
                p, m = np.median(buf, axis=0)
                self.baseline = (float(p), float(m))
                out.append(Contact(True, t, self.baseline[0], self.baseline[1]))
                # the latest W samples are already here: classify at once, not W samples later
                for bp, bm in buf[-s.window :]:
                    self.window.append((bp - p, bm - m, False))
                if len(self.window) == s.window:
                    arr = np.asarray(self.window, dtype=np.float64)
                    out.append(Window(t, seq, arr[:, :2], gap))
            return out
        if gap and self.missing > s.max_gap:
            self.window.clear()
        self.window.append((pressure_pa - self.baseline[0], mic - self.baseline[1], gap))
        while len(self.window) > s.window:
            self.window.popleft()
        self.since_output += 1
        if len(self.window) == s.window and self.since_output >= s.step:
            self.since_output = 0
            arr = np.asarray(self.window, dtype=np.float64)
            out.append(Window(t, seq, arr[:, :2], bool(arr[:, 2].any())))
        return out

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
        self.baseline = None
        self.baseline_buf = []
        self.window.clear()
        self.since_output = 0
        out.append(Contact(True, t))

    def _end(self, t: float, out: list[Output]) -> None:
        self.in_contact = False
        self.edge_count = 0
        self.baseline = None
        self.window.clear()
        out.append(Contact(False, t))
