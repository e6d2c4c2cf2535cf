"""Window-by-window scores against per-sample truth, strictly, with the trivial baseline beside.

The paper's accuracy (the instructed gesture or hold, over all detections of a hug) is met in
full by a classifier that always says "hold". Here a window counts for the class that covers
at least three quarters of its truth samples (the training's own labelling threshold; windows
across a change count for none), and a class is served only by naming it: each class's recall
and precision, their means (balanced accuracy, macro-F1) over the classes with enough windows,
and plain accuracy. The same scores for "hold" on every window go beside, so a figure can be
read against what doing nothing earns: its balanced accuracy is 1/k over k classes.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from services.perception.dataset import CLASSES

SAMPLE_RATE_HZ = 45.0
PURITY = 0.75
MIN_WINDOWS = 8
"""A class with fewer windows of its own is not scored: too few to say anything."""
MIN_RUN_S = 0.3
"""A gesture's onset is the first sample of a run of it lasting at least this long."""
LATE_S = 1.0
"""A first detection later than this after its run ended belongs to something else."""

TRUTH_CLASS: dict[str, str] = {
    "none": "hold",  # hands off inside a window (a re-grip, the hug's edges): no gesture
    "hold": "hold",
    "rub": "rub",
    "pat": "pat",
    "squeeze": "squeeze",
    "squeeze-rub": "squeeze",  # the combined gestures are squeezes to the classifier
    "squeeze-pat": "squeeze",
}
_INDEX = {c: i for i, c in enumerate(CLASSES)}


def truth_class(label: str) -> str:
    """A per-sample truth label (corpus vocabulary) → the classifier's class."""
    try:
        return TRUTH_CLASS[label]
    except KeyError:
        raise ValueError(f"{label!r} is not a truth label ({', '.join(TRUTH_CLASS)})") from None


def class_codes(labels: Iterable[str]) -> NDArray[np.int8]:
    """Per-sample truth labels → indices into CLASSES."""
    return np.array([_INDEX[truth_class(x)] for x in labels], dtype=np.int8)


def majority_class(codes: ArrayLike) -> str | None:
    """The class of at least PURITY of these samples (CLASSES indices), else None."""
    arr = np.asarray(codes, dtype=np.int64)
    if not len(arr):
        return None
    counts = np.bincount(arr, minlength=len(CLASSES))
    top = int(counts.argmax())
    return CLASSES[top] if counts[top] >= PURITY * len(arr) else None


class TruthTimeline:
    """Per-sample truth of one recording on the clock the detections are stamped with."""

    def __init__(self, times: ArrayLike, labels: Iterable[str]) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.codes = class_codes(labels)
        if len(self.codes) != len(self.times):
            raise ValueError(f"{len(self.times)} times but {len(self.codes)} truth labels")

    def window_class(self, t_end: float, span_s: float) -> str | None:
        """The class of the window of truth samples with times in [t_end − span_s, t_end];
        None when the truth does not reach back that far or no class has PURITY of it."""
        start = t_end - span_s
        if not len(self.times) or start < self.times[0] - 0.5 / SAMPLE_RATE_HZ:
            return None
        lo = int(np.searchsorted(self.times, start, side="left"))
        hi = int(np.searchsorted(self.times, t_end, side="right"))
        return majority_class(self.codes[lo:hi])

    def onsets(self, min_s: float = MIN_RUN_S) -> list[tuple[str, float, float]]:
        """(gesture, onset, end) of every run of one gesture class lasting at least ``min_s``;
        hold is no gesture."""
        if not len(self.codes):
            return []
        change = np.flatnonzero(np.diff(self.codes)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(self.codes)]])
        out = []
        for a, b in zip(starts, ends, strict=True):
            name = CLASSES[int(self.codes[a])]
            t_end = self.times[b] if b < len(self.times) else self.times[-1]
            if name != "hold" and t_end - self.times[a] >= min_s:
                out.append((name, float(self.times[a]), float(t_end)))
        return out


def onset_delays(
    runs: Sequence[tuple[str, float, float]], detections: Sequence[tuple[float, str]]
) -> tuple[dict[str, list[float]], dict[str, int]]:
    """Per gesture: the delays from each run's onset to the first detection naming it (at or
    after the onset, at most LATE_S after the run's end), and how many runs had none."""
    delays: dict[str, list[float]] = {}
    missed: dict[str, int] = {}
    for gesture, onset, end in runs:
        hit = next((t for t, label in detections if label == gesture and t >= onset), None)
        if hit is not None and hit <= end + LATE_S:
            delays.setdefault(gesture, []).append(hit - onset)
        else:
            missed[gesture] = missed.get(gesture, 0) + 1
    return delays, missed


@dataclass(frozen=True)
class Scores:
    """Scores of (true class, predicted class) windows; confusion rows true, columns predicted,
    both in CLASSES order."""

    confusion: tuple[tuple[int, ...], ...]

    @property
    def matrix(self) -> NDArray[np.int64]:
        return np.asarray(self.confusion, dtype=np.int64).reshape(len(CLASSES), len(CLASSES))

    @property
    def total(self) -> int:
        return int(self.matrix.sum())

    @property
    def windows(self) -> dict[str, int]:
        """Windows of each true class that has any."""
        rows = self.matrix.sum(axis=1)
        return {c: int(n) for c, n in zip(CLASSES, rows, strict=True) if n}

    @property
    def hits(self) -> dict[str, int]:
        """Of those, the ones named as that class."""
        diag = np.diag(self.matrix)
        return {c: int(diag[_INDEX[c]]) for c in self.windows}

    @property
    def scored(self) -> tuple[str, ...]:
        """The classes with at least MIN_WINDOWS windows: the ones the means run over."""
        return tuple(c for c, n in self.windows.items() if n >= MIN_WINDOWS)

    @property
    def recall(self) -> dict[str, float]:
        m = self.matrix
        return {c: float(m[_INDEX[c], _INDEX[c]] / m[_INDEX[c]].sum()) for c in self.scored}

    @property
    def precision(self) -> dict[str, float]:
        """Of the windows named c, the share that were c (0 when c was never named)."""
        m = self.matrix
        out = {}
        for c in self.scored:
            named = m[:, _INDEX[c]].sum()
            out[c] = float(m[_INDEX[c], _INDEX[c]] / named) if named else 0.0
        return out

    @property
    def f1(self) -> dict[str, float]:
        p, r = self.precision, self.recall
        return {c: 2 * p[c] * r[c] / (p[c] + r[c]) if p[c] + r[c] else 0.0 for c in self.scored}

    @property
    def balanced_accuracy(self) -> float:
        recall = self.recall
        return sum(recall.values()) / len(recall) if recall else 0.0

    @property
    def balanced(self) -> float:
        return self.balanced_accuracy

    @property
    def macro_f1(self) -> float:
        f1 = self.f1
        return sum(f1.values()) / len(f1) if f1 else 0.0

    @property
    def accuracy(self) -> float:
        total = self.total
        return float(np.trace(self.matrix) / total) if total else float("nan")

    def always_hold(self) -> Scores:
        """The same windows, every one named "hold"."""
        m = np.zeros_like(self.matrix)
        m[:, _INDEX["hold"]] = self.matrix.sum(axis=1)
        return Scores(_frozen(m))

    def __add__(self, other: Scores) -> Scores:
        return Scores(_frozen(self.matrix + other.matrix))

    def summary(self) -> dict[str, Any]:
        """The figures as plain data, for JSON."""
        return {
            "windows": self.total,
            "accuracy": self.accuracy,
            "balanced_accuracy": self.balanced_accuracy,
            "macro_f1": self.macro_f1,
            "recall": self.recall,
            "precision": self.precision,
            "f1": self.f1,
            "confusion": [list(r) for r in self.confusion],
            "classes": list(CLASSES),
        }


def _frozen(m: NDArray[np.int64]) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(int(x) for x in row) for row in m)


def scores(pairs: Iterable[tuple[str | None, str]]) -> Scores:
    """(true class or None, predicted class) per window → Scores; None is not scored."""
    m = np.zeros((len(CLASSES), len(CLASSES)), dtype=np.int64)
    for truth, predicted in pairs:
        if truth is not None:
            m[_INDEX[truth], _INDEX[predicted]] += 1
    return Scores(_frozen(m))


def scores_of(truth: ArrayLike, predicted: ArrayLike) -> Scores:
    """Scores of two equally long arrays of class names (every window scored)."""
    t = np.asarray(truth).astype(str)
    p = np.asarray(predicted).astype(str)
    return scores(zip(t.tolist(), p.tolist(), strict=True))
