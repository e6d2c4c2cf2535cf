"""Gesture estimates scored window by window against the simulator's truth, strictly.

The paper's accuracy (the instructed gesture or hold, over all detections of a hug) is met in
full by a classifier that always says "hold". Here a window counts for the class that covers
at least three quarters of its samples in the simulator's per-sample truth (the training's own
labelling threshold; windows across a change count for none), and a class is served only by
naming it: the score is each class's recall and their mean, the balanced accuracy. "Hold" for
everything has a recall of 0 on every gesture and a balanced accuracy of 1/k over k classes.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from services.perception.recordings import Recording
from sim.touch.labels import Action, Label
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import sample_person
from sim.touch.script import instructed_hug_script

TRUTH_CLASS: dict[int, str] = {
    Label.NONE: "hold",  # hands off inside a window (a re-grip, the hug's edges): no gesture
    Label.HOLD: "hold",
    Label.RUB: "rub",
    Label.PAT: "pat",
    Label.SQUEEZE: "squeeze",
    Label.SQUEEZE_RUB: "squeeze",  # the combined gestures are squeezes to the classifier
    Label.SQUEEZE_PAT: "squeeze",
}
PURITY = 0.75
MIN_WINDOWS = 8
"""A class with fewer windows of its own is not scored: too few to say anything."""
MIN_BALANCED = 0.6
MIN_RECALL = 0.4


def scripted_hugs(actions: Sequence[Action], seed: int) -> list[HugTrace]:
    """One fresh simulated person's instructed hugs, one per action, with their truth."""
    rng = np.random.default_rng(seed)
    person = sample_person(rng, person_id="fresh")
    return [simulate_hug(person, instructed_hug_script(person, a, rng), rng) for a in actions]


def as_recording(trace: HugTrace, hug_id: str, action: Action) -> Recording:
    return Recording(
        hug_id,
        "fresh",
        action.value,
        trace.t,
        trace.pressure_pa,
        trace.mic.astype(np.float64),
        (),
        (),
    )


class Timeline:
    """Per-sample truth on the clock the estimates are stamped with."""

    def __init__(self, times: ArrayLike, labels: ArrayLike) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.labels = np.asarray(labels, dtype=np.int64)

    def nearest(self, t: float) -> int:
        """The index of the sample nearest ``t``."""
        i = int(np.searchsorted(self.times, t))
        if i > 0 and (i == len(self.times) or t - self.times[i - 1] < self.times[i] - t):
            i -= 1
        return i

    def window_class(self, end_t: float, samples: int) -> str | None:
        """The class of the window of ``samples`` ending at the sample nearest ``end_t``."""
        i = self.nearest(end_t)
        if i + 1 < samples:
            return None
        classes = Counter(TRUTH_CLASS[int(k)] for k in self.labels[i + 1 - samples : i + 1])
        top, count = classes.most_common(1)[0]
        return top if count >= PURITY * samples else None


@dataclass(frozen=True)
class Score:
    windows: dict[str, int]  # windows of each true class
    hits: dict[str, int]  # of those, the ones named as that class

    @property
    def recall(self) -> dict[str, float]:
        return {c: self.hits.get(c, 0) / n for c, n in self.windows.items() if n >= MIN_WINDOWS}

    @property
    def balanced(self) -> float:
        recall = self.recall
        return sum(recall.values()) / len(recall) if recall else 0.0


def score(pairs: Iterable[tuple[str | None, str]]) -> Score:
    """(true class or None, predicted label) per window → per-class counts."""
    windows: Counter[str] = Counter()
    hits: Counter[str] = Counter()
    for truth, predicted in pairs:
        if truth is None:
            continue
        windows[truth] += 1
        hits[truth] += predicted == truth
    return Score(dict(windows), dict(hits))


def check_strict(
    result: Score, min_balanced: float = MIN_BALANCED, min_recall: float = MIN_RECALL
) -> None:
    """Fails unless a gesture was scored, the balanced accuracy and every class's recall reach
    their bounds."""
    recall = result.recall
    assert any(c != "hold" for c in recall), f"no gesture to score: {result}"
    short = {c: round(r, 3) for c, r in recall.items() if r < min_recall}
    assert not short, f"recall below {min_recall}: {short} ({result})"
    assert result.balanced >= min_balanced, (
        f"balanced accuracy {result.balanced:.3f} below {min_balanced} ({result})"
    )
