"""A recording's chest data cut into hugs for a training corpus, without any I/O.

Everything here works on Unix seconds, the clock of the chest samples' ``t``. Hugs are cut
from the chest stream by contact, taken from the best source the recording has: perception's
contact events, else the simulator's touch truth, else the live perception's own pressure rule
run over the samples. Spans closer than ``MERGE_GAP_S`` are one hug (a re-grip), and each hug
is written with ``margin_s`` of untouched samples on either side (never past half-way to the
next hug), so the trainer's own contact rule finds the rest before the hands land.

Gesture intervals come from the simulator's touch truth (rub, pat, squeeze and the combined
squeezes; hold, shift and re-grip are hold), or from an annotations file, or nowhere: then a
hug carries only its ``hug`` mark and a training would learn hold from it. The corpus's
files (docs/corpus-format.md) are written from the plan by ``common.export_files``.
"""

from __future__ import annotations

import bisect
import math
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

GESTURES = ("rub", "pat", "squeeze", "squeeze-rub", "squeeze-pat")
ACTIONS = ("idle", "hold", *GESTURES, "shift", "regrip")
MARGIN_S = 2.0
MERGE_GAP_S = 1.5
USER_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")


class ExportError(ValueError):
    """Input that cannot be exported; the message names the file (and line)."""


@dataclass(frozen=True)
class Samples:
    """The chest stream in time order."""

    t: NDArray[np.float64]
    seq: NDArray[np.int64]
    pressure_pa: NDArray[np.float64]
    mic: NDArray[np.int64]

    @classmethod
    def of(cls, rows: Sequence[tuple[float, int, float, int]]) -> Samples:
        """From (t, seq, pressure_pa, mic) rows in arrival order, sorted by t."""
        arr = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
        order = np.argsort(arr[:, 0], kind="stable")
        arr = arr[order]
        return cls(arr[:, 0], arr[:, 1].astype(np.int64), arr[:, 2], arr[:, 3].astype(np.int64))

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Touch:
    """The simulator's touch truth: from ``since`` on, the hands do ``action``."""

    since: float
    action: str
    contact: bool
    visitor: int
    hug: int

    @property
    def state(self) -> tuple[str, bool, int, int]:
        return (self.action, self.contact, self.visitor, self.hug)


@dataclass(frozen=True)
class Mark:
    start: float
    end: float
    label: str


@dataclass(frozen=True)
class Span:
    start: float
    end: float


@dataclass(frozen=True)
class Gap:
    """Chest samples missing before the sample at ``t`` (sequence numbers jumped), or a
    restart of the numbering (``missing`` = 0)."""

    t: float
    missing: int


@dataclass(frozen=True)
class Hug:
    hug_id: str
    user_id: str
    index: int  # 1-based, per user
    visitor: int | None
    contact: Span  # absolute
    first: int  # sample range [first, stop)
    stop: int
    gestures: tuple[Mark, ...]  # absolute, inside the hug's samples
    missing: int  # samples lost inside the hug

    @property
    def stem(self) -> str:
        return f"{self.user_id}/H{self.index:02d}"


@dataclass(frozen=True)
class Plan:
    hugs: tuple[Hug, ...]
    contact_source: str  # perception, truth or pressure
    annotation_source: str  # truth, file or none
    gaps: tuple[Gap, ...]
    notes: tuple[str, ...]  # warnings for the user


@dataclass
class Inputs:
    """What a recording gives, on one robot's keys."""

    samples: Samples
    edges: list[tuple[float, bool]] = field(default_factory=list)  # perception/contact
    touches: list[Touch] = field(default_factory=list)  # sim/truth "touch"
    visitors: list[tuple[float, int]] = field(default_factory=list)  # sim/truth "visitor"


# --- the truth ---------------------------------------------------------------------------
def timeline(touches: Iterable[Touch]) -> list[Touch]:
    """The touch changes in time order, each state once (refreshes and repeats dropped)."""
    out: list[Touch] = []
    for touch in sorted(touches, key=lambda x: x.since):
        if not out or touch.state != out[-1].state:
            out.append(touch)
    return out


def touch_at(line: Sequence[Touch], t: float) -> Touch | None:
    i = bisect.bisect_right([x.since for x in line], t) - 1
    return line[i] if i >= 0 else None


def segments(line: Sequence[Touch], end: float) -> list[tuple[float, float, Touch]]:
    """Each state with its start and end (the next change, or ``end`` for the last)."""
    if not line:
        return []
    ends = [x.since for x in line[1:]] + [max(end, line[-1].since)]
    return [(x.since, e, x) for x, e in zip(line, ends, strict=True)]


# --- contact spans -----------------------------------------------------------------------
def spans_from_edges(edges: Iterable[tuple[float, bool]], end: float) -> list[Span]:
    """Contact on/off events as spans; an 'on' while on (the baseline's) is no new edge."""
    spans: list[Span] = []
    start: float | None = None
    for t, on in sorted(edges):
        if on and start is None:
            start = t
        elif not on and start is not None:
            spans.append(Span(start, t))
            start = None
    if start is not None:
        spans.append(Span(start, end))
    return spans


def spans_from_touch(line: Sequence[Touch], end: float) -> list[Span]:
    """One span per hug number: its first contact to the end of its last contact."""
    spans: dict[int, Span] = {}
    for start, stop, touch in segments(line, end):
        if not touch.contact or touch.hug <= 0:
            continue
        known = spans.get(touch.hug)
        spans[touch.hug] = Span(known.start if known else start, stop)
    return sorted(spans.values(), key=lambda s: s.start)


def spans_from_pressure(samples: Samples) -> list[Span]:
    """The live perception's contact rule (services/perception/stream.py: 12 Pa above the
    resting median for 3 samples on, back below 6 Pa for 9 samples off) over the samples."""
    from services.perception.stream import ChestStream, Contact, StreamSettings

    stream = ChestStream(StreamSettings(step=10**9))
    edges: list[tuple[float, bool]] = []
    for i in range(len(samples)):
        t = float(samples.t[i])
        for out in stream.feed(i, t, float(samples.pressure_pa[i]), float(samples.mic[i])):
            if isinstance(out, Contact) and out.baseline_pa is None:
                edges.append((t, out.on))
    return spans_from_edges(edges, float(samples.t[-1]))


def merge(spans: Sequence[Span], gap_s: float = MERGE_GAP_S) -> list[Span]:
    out: list[Span] = []
    for span in sorted(spans, key=lambda s: s.start):
        if out and span.start - out[-1].end < gap_s:
            out[-1] = Span(out[-1].start, max(out[-1].end, span.end))
        else:
            out.append(span)
    return out


def windows(spans: Sequence[Span], margin_s: float) -> list[Span]:
    """Each span widened by the margin, but never past half-way to its neighbours."""
    out = []
    for i, span in enumerate(spans):
        lo = span.start - margin_s
        hi = span.end + margin_s
        if i > 0:
            lo = max(lo, (spans[i - 1].end + span.start) / 2)
        if i + 1 < len(spans):
            hi = min(hi, (span.end + spans[i + 1].start) / 2)
        out.append(Span(lo, hi))
    return out


# --- gestures ----------------------------------------------------------------------------
def marks_from_touch(line: Sequence[Touch], end: float) -> list[Mark]:
    """The truth's gesture segments as intervals (consecutive ones of one label joined)."""
    marks: list[Mark] = []
    for start, stop, touch in segments(line, end):
        if touch.action not in GESTURES or stop <= start:
            continue
        if marks and marks[-1].label == touch.action and abs(marks[-1].end - start) < 1e-9:
            marks[-1] = Mark(marks[-1].start, stop, touch.action)
        else:
            marks.append(Mark(start, stop, touch.action))
    return marks


def clip(marks: Iterable[Mark], lo: float, hi: float) -> list[Mark]:
    return [
        Mark(max(m.start, lo), min(m.end, hi), m.label)
        for m in marks
        if min(m.end, hi) > max(m.start, lo)
    ]


def parse_annotations(text: str, name: str, recording_start: float) -> list[Mark]:
    """An annotations file: a header ``start_s,end_s,label`` (seconds from the recording's
    start) or ``start_unix,end_unix,label`` (Unix time), then one interval a line; blank lines
    and lines starting with ``#`` are skipped. Labels: the gestures, or hold (dropped: it is
    what no interval covers anyway)."""
    lines = text.splitlines()
    rows = [(n, line.strip()) for n, line in enumerate(lines, 1)]
    rows = [(n, line) for n, line in rows if line and not line.startswith("#")]
    if not rows:
        raise ExportError(f"{name}: empty: expected a header start_s,end_s,label")
    n, header = rows[0]
    columns = [c.strip() for c in header.split(",")]
    origins = {"start_s,end_s,label": recording_start, "start_unix,end_unix,label": 0.0}
    origin = origins.get(",".join(columns))
    if origin is None:
        raise ExportError(
            f"{name}:{n}: header {header!r}: expected start_s,end_s,label (seconds from the "
            "recording's start) or start_unix,end_unix,label (Unix time)"
        )
    marks = [_mark(name, n, line, origin) for n, line in rows[1:]]
    return [m for m in marks if m.label != "hold"]


def _mark(name: str, n: int, line: str, origin: float) -> Mark:
    parts = [p.strip() for p in line.split(",")]
    if len(parts) != 3:
        raise ExportError(f"{name}:{n}: {line!r}: expected 3 columns, got {len(parts)}")
    try:
        start, end = float(parts[0]) + origin, float(parts[1]) + origin
    except ValueError:
        raise ExportError(f"{name}:{n}: {line!r}: start and end must be numbers") from None
    if not (math.isfinite(start) and math.isfinite(end)):
        raise ExportError(f"{name}:{n}: {line!r}: start and end must be finite")
    if end <= start:
        raise ExportError(f"{name}:{n}: {line!r}: the end is not after the start")
    if parts[2] not in ("hold", *GESTURES):
        raise ExportError(
            f"{name}:{n}: label {parts[2]!r} is not one of hold, {', '.join(GESTURES)}"
        )
    return Mark(start, end, parts[2])


# --- gaps --------------------------------------------------------------------------------
def gaps(seq_t: Iterable[tuple[int, float]]) -> list[Gap]:
    """Jumps in the chest samples' sequence numbers, in time order: missing samples, or a
    restart (a number at or below the last: the sensor started again)."""
    out: list[Gap] = []
    last: int | None = None
    for seq, t in seq_t:
        if last is not None and seq != last + 1:
            out.append(Gap(t, seq - last - 1 if seq > last else 0))
        last = seq
    return out


# --- the plan ----------------------------------------------------------------------------
def _visitor_of(span: Span, line: Sequence[Touch], visitors: Sequence[tuple[float, int]]) -> int:
    """The visitor whose hands were on during most of the span, else who stood there."""
    overlap: dict[int, float] = {}
    for start, stop, touch in segments(line, span.end):
        if touch.contact and touch.visitor > 0:
            both = max(0.0, min(stop, span.end) - max(start, span.start))
            overlap[touch.visitor] = overlap.get(touch.visitor, 0.0) + both
    best = max(overlap, key=lambda v: overlap[v], default=None)
    if best is not None and overlap[best] > 0:
        return best
    times = [t for t, _ in visitors]
    i = bisect.bisect_right(times, (span.start + span.end) / 2) - 1
    return visitors[i][1] if i >= 0 else 0


def check_user(name: str) -> str:
    if not USER_ID.match(name):
        raise ExportError(
            f"user {name!r}: use 1-32 letters, digits, '_' or '-' (it names a directory)"
        )
    return name


def _contact(inputs: Inputs, line: Sequence[Touch]) -> tuple[str, list[Span]]:
    end = float(inputs.samples.t[-1])
    if inputs.edges:
        return "perception", spans_from_edges(inputs.edges, end)
    if line:
        return "truth", spans_from_touch(line, end)
    return "pressure", spans_from_pressure(inputs.samples)


def plan(
    inputs: Inputs,
    marks: Sequence[Mark] | None = None,
    user: str | None = None,
    margin_s: float = MARGIN_S,
) -> Plan:
    """Cut the hugs, name their users and give each its gesture intervals.

    ``marks``: an annotations file's intervals (they win over the truth); ``user``: one user
    for every hug (else one per simulated visitor when the truth knows them, else U01).
    """
    samples = inputs.samples
    if len(samples) < 2:
        raise ExportError("fewer than 2 chest samples")
    line = timeline(inputs.touches)
    source, raw = _contact(inputs, line)
    spans = merge(raw)
    given, annotated = _gesture_source(marks, line, float(samples.t[-1]))
    by_visitor = user is None and bool(line or inputs.visitors)
    seq_gaps = gaps(zip(samples.seq.tolist(), samples.t.tolist(), strict=True))
    notes: list[str] = []
    hugs: list[Hug] = []
    per_user: Counter[str] = Counter()
    for span, win in zip(spans, windows(spans, margin_s), strict=True):
        first = int(np.searchsorted(samples.t, win.start, side="left"))
        stop = int(np.searchsorted(samples.t, win.end, side="right"))
        if stop - first < 2:
            notes.append(f"contact at {span.start:.3f}: no chest samples around it, skipped")
            continue
        lo, hi = float(samples.t[first]), float(samples.t[stop - 1])
        visitor = _visitor_of(span, line, inputs.visitors) if by_visitor else None
        name = user or (f"V{visitor:02d}" if visitor is not None else "U01")
        per_user[name] += 1
        hug = Hug(
            hug_id=f"{name}-H{per_user[name]:02d}",
            user_id=name,
            index=per_user[name],
            visitor=visitor,
            contact=Span(max(span.start, lo), min(span.end, hi)),
            first=first,
            stop=stop,
            gestures=tuple(clip(given, lo, hi)),
            missing=sum(g.missing for g in seq_gaps if lo < g.t <= hi),
        )
        hugs.append(hug)
        if hug.missing:
            notes.append(f"{hug.hug_id}: {hug.missing} chest samples missing inside")
    outside = _outside(given, hugs, samples)
    if annotated == "file" and outside:
        notes.append(f"{outside} of {len(given)} annotated intervals fall in no hug: not used")
    return Plan(tuple(hugs), source, annotated, tuple(seq_gaps), tuple(notes))


def _gesture_source(
    marks: Sequence[Mark] | None, line: Sequence[Touch], end: float
) -> tuple[list[Mark], str]:
    if marks is not None:
        return list(marks), "file"
    if line:
        return marks_from_touch(line, end), "truth"
    return [], "none"


def _outside(marks: Sequence[Mark], hugs: Sequence[Hug], samples: Samples) -> int:
    """How many intervals overlap none of the hugs' samples."""
    ranges = [(float(samples.t[h.first]), float(samples.t[h.stop - 1])) for h in hugs]
    return sum(not any(min(m.end, hi) > max(m.start, lo) for lo, hi in ranges) for m in marks)
