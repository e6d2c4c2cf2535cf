"""From recordings to labelled feature rows, the paper's way (§06 "Detection and Classification").

Per hug: hug start and end from pressure (the same contact rule the live service uses),
baseline = median of the first 150 samples after the start, subtracted; segments of W samples
with overlap O; a segment takes a gesture's label when its overlap with that gesture's
annotated interval is above T (the larger overlap wins), otherwise it is a hold. Combined
gestures (squeeze-rub, squeeze-pat) count as squeezes: the robot's answer to both is the
squeeze row, and the live classifier speaks only hold, rub, pat and squeeze.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from services.perception.features import extract
from services.perception.recordings import Interval, Recording
from services.perception.stream import ChestStream, Contact, StreamSettings

CLASSES = ("hold", "pat", "rub", "squeeze")  # scikit-learn's sorted order
GESTURE_OF = {
    "hold": "hold",
    "rub": "rub",
    "pat": "pat",
    "squeeze": "squeeze",
    "squeeze-rub": "squeeze",
    "squeeze-pat": "squeeze",
}


@dataclass(frozen=True)
class HugSpan:
    start: int  # first sample of contact
    end: int  # one past the last sample of contact
    baseline_pa: float
    baseline_mic: float


def find_hug(rec: Recording, settings: StreamSettings | None = None) -> HugSpan | None:
    """Where contact starts and ends, with its baseline; None when no hug was felt."""
    stream = ChestStream(settings or StreamSettings(step=10**9))
    start = end = None
    baseline: tuple[float, float] | None = None
    for i, (t, p, m) in enumerate(zip(rec.t, rec.pressure_pa, rec.mic, strict=True)):
        for out in stream.feed(i, float(t), float(p), float(m)):
            if isinstance(out, Contact):
                if out.on and out.baseline_pa is None and start is None:
                    start = i - stream.settings.on_samples + 1
                elif out.on and out.baseline_pa is not None and baseline is None:
                    baseline = (out.baseline_pa, float(out.baseline_mic or 0.0))
                elif not out.on and start is not None:
                    end = i - stream.settings.off_samples + 1
        if end is not None:
            break
    if start is None or baseline is None:
        return None
    return HugSpan(start, end if end is not None else len(rec.t), baseline[0], baseline[1])


@dataclass(frozen=True)
class Segments:
    windows: NDArray[np.float64]  # (n, W, 2), baseline-subtracted
    t0: NDArray[np.float64]  # segment start and end times
    t1: NDArray[np.float64]
    hug: NDArray[np.int32]  # index of the recording each segment came from


def segment(
    recs: list[Recording], spans: list[HugSpan | None], window: int, overlap: int
) -> Segments:
    step = window - overlap
    parts, t0s, t1s, hugs = [], [], [], []
    for index, (rec, span) in enumerate(zip(recs, spans, strict=True)):
        if span is None or span.end - span.start < window:
            continue
        sig = np.stack(
            [
                rec.pressure_pa[span.start : span.end] - span.baseline_pa,
                rec.mic[span.start : span.end] - span.baseline_mic,
            ],
            axis=1,
        )
        views = sliding_window_view(sig, window, axis=0)[::step]  # (k, 2, W)
        starts = np.arange(len(views)) * step + span.start
        parts.append(np.moveaxis(views, 1, 2))
        t0s.append(rec.t[starts])
        t1s.append(rec.t[starts + window - 1])
        hugs.append(np.full(len(views), index, dtype=np.int32))
    if not parts:
        raise ValueError(f"no hug in these recordings is longer than a window of {window}")
    return Segments(
        np.concatenate(parts), np.concatenate(t0s), np.concatenate(t1s), np.concatenate(hugs)
    )


def label_segments(seg: Segments, recs: list[Recording], threshold: float) -> NDArray[np.str_]:
    """Each segment's class by the overlap rule (fraction of the segment's duration > T)."""
    labels = np.full(len(seg.t0), "hold", dtype="<U7")
    best = np.zeros(len(seg.t0))
    duration = np.maximum(seg.t1 - seg.t0, 1e-9)
    for index, rec in enumerate(recs):
        rows = np.flatnonzero(seg.hug == index)
        if not len(rows):
            continue
        for iv in rec.intervals:
            gesture = GESTURE_OF.get(iv.label)
            if gesture is None or gesture == "hold":
                continue
            ov = np.clip(
                np.minimum(seg.t1[rows], iv.end_s) - np.maximum(seg.t0[rows], iv.start_s), 0, None
            )
            frac = ov / duration[rows]
            take = (frac > threshold) & (frac > best[rows])
            labels[rows[take]] = gesture
            best[rows[take]] = frac[take]
    return labels


def features_of(seg: Segments, batch: int = 20_000) -> NDArray[np.float64]:
    """The 80 features of every segment, in batches to bound memory."""
    return np.concatenate(
        [extract(seg.windows[i : i + batch]) for i in range(0, len(seg.windows), batch)]
    )


def intervals_as_gestures(intervals: tuple[Interval, ...]) -> list[tuple[float, float, str]]:
    return [
        (iv.start_s, iv.end_s, GESTURE_OF[iv.label]) for iv in intervals if iv.label in GESTURE_OF
    ]
