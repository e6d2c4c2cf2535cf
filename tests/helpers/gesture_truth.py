"""Gesture estimates scored window by window against the simulator's truth, strictly.

The scoring itself is ``services.perception.scoring`` (a window counts for the class covering
three quarters of its truth samples; balanced accuracy = the mean recall of the classes with
enough windows); this module adds what the tests need around it: a fresh simulated person's
scripted hugs, a timeline of the simulator's integer labels, and a pass/fail check.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from services.perception.recordings import Recording
from services.perception.scoring import MIN_WINDOWS, PURITY, Scores, class_codes, majority_class
from services.perception.scoring import scores as _scores
from sim.touch.labels import LABEL_NAMES, Action
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import sample_person
from sim.touch.script import instructed_hug_script

__all__ = [
    "MIN_WINDOWS",
    "PURITY",
    "Score",
    "Timeline",
    "as_recording",
    "check_strict",
    "score",
    "scripted_hugs",
]
Score = Scores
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
        tuple(LABEL_NAMES[int(k)] for k in trace.label),
    )


class Timeline:
    """Per-sample truth (the simulator's integer labels) on the clock the estimates are
    stamped with."""

    def __init__(self, times: ArrayLike, labels: ArrayLike) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.labels = np.asarray(labels, dtype=np.int64)
        self.codes = class_codes(LABEL_NAMES[int(k)] for k in self.labels)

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
        return majority_class(self.codes[i + 1 - samples : i + 1])


def score(pairs: Iterable[tuple[str | None, str]]) -> Score:
    """(true class or None, predicted label) per window → per-class counts."""
    return _scores(pairs)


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
