"""The human annotator: gesture intervals as the paper's author marked them by eye.

The paper's annotator looked at the pressure and microphone plots and marked the hug's start
and end and each touch gesture. We start from the truth and add what a person looking at the
plots does: boundaries a little off (`annotation_jitter_s`), consecutive bouts of the same
gesture with a short pause between marked as one, now and then a confusable label
(`label_noise`), and body shifts, which look like rubs, marked as rubs fairly often.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.touch.labels import ACTIVE_LABELS, Action, Label
from sim.touch.model import HugTrace

HUG = "hug"
"""Annotation label of the interval from hug start to hug end."""
MERGE_GAP_S = 0.6
"""Pauses shorter than this between two bouts of one gesture are not marked."""
CONFUSABLE: dict[Label, tuple[Label, ...]] = {
    Label.RUB: (Label.PAT,),
    Label.PAT: (Label.RUB,),
    Label.SQUEEZE: (Label.SQUEEZE_RUB, Label.HOLD),
    Label.SQUEEZE_RUB: (Label.RUB, Label.SQUEEZE),
    Label.SQUEEZE_PAT: (Label.PAT, Label.SQUEEZE),
}
"""What a mislabelled bout is taken for; `hold` means the bout is not marked at all."""


@dataclass(frozen=True)
class Annotation:
    start_s: float
    end_s: float
    label: str


def _bouts(trace: HugTrace) -> list[tuple[float, float, Label]]:
    bouts: list[tuple[float, float, Label]] = []
    for seg in trace.segments:
        if seg.action.label in ACTIVE_LABELS:
            bouts.append((seg.start_s, seg.end_s, seg.action.label))
        elif seg.action is Action.SHIFT:
            bouts.append((seg.start_s, seg.end_s, Label.HOLD))
    return bouts


def annotate(
    trace: HugTrace,
    rng: np.random.Generator,
    jitter_s: float = 0.15,
    label_noise: float = 0.03,
) -> tuple[Annotation, ...]:
    """The annotator's marks for one recording: first the hug, then gesture intervals."""
    touching = [s for s in trace.segments if s.action is not Action.IDLE]
    if not touching:
        return ()
    hug_start = touching[0].start_s + abs(rng.normal(0.0, jitter_s / 3))
    hug_end = touching[-1].end_s + rng.normal(0.0, jitter_s / 3)
    shift_as_rub = min(1.0, 10.0 * label_noise)

    marked: list[tuple[float, float, Label]] = []
    for start, end, truth in _bouts(trace):
        label = truth
        if truth is Label.HOLD:
            if rng.random() >= shift_as_rub:
                continue
            label = Label.RUB
        elif rng.random() < label_noise:
            options = CONFUSABLE[truth]
            label = options[int(rng.integers(len(options)))]
            if label is Label.HOLD:
                continue
        if marked and marked[-1][2] is label and start - marked[-1][1] < MERGE_GAP_S:
            marked[-1] = (marked[-1][0], end, label)
        else:
            marked.append((start, end, label))

    out = [Annotation(round(hug_start, 3), round(hug_end, 3), HUG)]
    for start, end, label in marked:
        a = float(np.clip(start + rng.normal(0.0, jitter_s), hug_start, hug_end))
        b = float(np.clip(end + rng.normal(0.0, jitter_s), hug_start, hug_end))
        if b - a >= 0.2:
            out.append(Annotation(round(a, 3), round(b, 3), label.text))
    return tuple(out)
