"""From recordings to labelled feature rows, the paper's way (§06 "Detection and Classification").

Per hug: hug start and end from pressure (the same contact rule the live service uses),
baseline = median of the first 150 samples after the start, subtracted; segments of W samples
with overlap O; a segment takes a gesture's label when its overlap with that gesture's
annotated interval is above T (the larger overlap wins), otherwise it is a hold. Combined
gestures (squeeze-rub, squeeze-pat) count as squeezes: the robot's answer to both is the
squeeze row, and the live classifier speaks only hold, rub, pat and squeeze.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from services.perception.features import extract
from services.perception.pipeline import PAPER, Pipeline
from services.perception.recordings import Interval, Recording
from services.perception.stream import ChestStream, Contact, StreamSettings, Window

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
    windows: NDArray[np.float64]  # (n, W, 2), against the stream's references
    t0: NDArray[np.float64]  # segment start and end times
    t1: NDArray[np.float64]
    hug: NDArray[np.int32]  # index of the recording each segment came from
    context: NDArray[np.float64]  # (n, K) the pipeline's context features, K may be 0


def stream_windows(rec: Recording, settings: StreamSettings) -> list[Window]:
    """Every window the live stream hands the classifier for this recording, in order."""
    stream = ChestStream(settings)
    out: list[Window] = []
    for i in range(len(rec.t)):
        for o in stream.feed(i, float(rec.t[i]), float(rec.pressure_pa[i]), float(rec.mic[i])):
            if isinstance(o, Window):
                out.append(o)
    return out


def pipeline_segments(
    recs: list[Recording], pipeline: Pipeline, skip: list[bool] | None = None
) -> Segments:
    """The windows the live stream of ``pipeline`` makes, a window every W - O samples, so
    training sees exactly what the service will (its references, its grid, its context)."""
    settings = pipeline.training_stream()
    span = (pipeline.window - 1) / pipeline.stream().rate_hz
    parts, t1s, hugs, contexts = [], [], [], []
    for index, rec in enumerate(recs):
        if skip is not None and skip[index]:
            continue
        windows = stream_windows(rec, settings)
        if not windows:
            continue
        parts.append(np.stack([w.samples for w in windows]))
        t1s.append(np.array([w.t for w in windows]))
        contexts.append(np.array([w.context for w in windows], dtype=np.float64))
        hugs.append(np.full(len(windows), index, dtype=np.int32))
    if not parts:
        raise ValueError(
            f"no hug in these recordings is longer than the baseline and a window of "
            f"{pipeline.window}"
        )
    t1 = np.concatenate(t1s)
    k = len(pipeline.context)
    return Segments(
        np.concatenate(parts),
        t1 - span,
        t1,
        np.concatenate(hugs),
        np.concatenate(contexts).reshape(len(t1), k),
    )


def contact_levels(recs: list[Recording]) -> NDArray[np.float64]:
    """Each hug's contact pressure (its baseline above the resting chamber), as live."""
    levels = []
    for rec in recs:
        stream = ChestStream(StreamSettings(step=10**9))
        for i in range(len(rec.t)):
            outs = stream.feed(i, float(rec.t[i]), float(rec.pressure_pa[i]), float(rec.mic[i]))
            found = [o for o in outs if isinstance(o, Contact) and o.baseline_pa is not None]
            if found and stream.resting is not None:
                levels.append(float(found[0].baseline_pa or 0.0) - stream.resting)
                break
    return np.asarray(levels, dtype=np.float64)


def fitted(pipeline: Pipeline, recs: list[Recording]) -> Pipeline:
    """The pipeline with its pressure reference set from the training people: their median
    contact pressure, so a typical person's pressure keeps its size in pascal."""
    if not pipeline.scale_ref_pa:
        return pipeline
    levels = contact_levels(recs)
    if not len(levels):
        raise ValueError("no hug in the training recordings reached its baseline")
    return pipeline.with_scale(round(float(np.median(levels)), 1))


def segment(
    recs: list[Recording],
    spans: list[HugSpan | None],
    window: int,
    overlap: int,
    base: Pipeline = PAPER,
) -> Segments:
    """A pipeline (the paper's by default) at window W and overlap O: the grid's points."""
    pipe = replace(base, window=window, overlap=overlap)
    return pipeline_segments(recs, pipe, [span is None for span in spans])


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
    """The 80 features of every segment, in batches to bound memory (its context apart)."""
    return np.concatenate(
        [extract(seg.windows[i : i + batch]) for i in range(0, len(seg.windows), batch)]
    )


def intervals_as_gestures(intervals: tuple[Interval, ...]) -> list[tuple[float, float, str]]:
    return [
        (iv.start_s, iv.end_s, GESTURE_OF[iv.label]) for iv in intervals if iv.label in GESTURE_OF
    ]
