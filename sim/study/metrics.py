"""What one hug of a session was, as plain facts: the study's figures are made from these.

Pure: a ``Session`` (the robot's journal, the chest stream with its truth, the participant's
outcomes) in, one ``HugFacts`` per hug out. Hug start and end are perception's (pressure
rising from and falling back to its resting value, the paper's rule); a detection is one
gesture estimate between them; the strict per-window scores use perception's scorer against
the per-sample truth (services/perception/scoring.py).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.behavior import core
from services.perception.scoring import LATE_S, Scores, TruthTimeline, scores
from sim.study.lockstep import DT, ArmRecord, Journal
from sim.study.session import HugOutcome, Session

RELEASE_NAMES = {
    "contact_off": "hands off",
    "released:torque": "lean back",
    "no_contact": "no contact (timeout)",
    "closing_timeout": "closing timeout",
    "arm_fault": "arm fault",
    "wizard": "operator",
}
"""The behavior's reasons for letting go, as a study names them (others: as they are)."""


@dataclass(frozen=True)
class Answer:
    """A true gesture bout and what the robot did about it."""

    gesture: str
    onset: float
    decided: float | None
    """When the behavior drew its answer to a detection of this gesture (None: no draw)."""
    chosen: str | None
    started: float | None
    """When the arms started the answer (``gesture_started``), None for a drawn hold."""

    @property
    def delay_s(self) -> float | None:
        return None if self.started is None else self.started - self.onset


@dataclass(frozen=True)
class HugFacts:
    user_id: str
    number: int
    phase: int
    instructed: str
    leans_back: bool
    outcome: str
    start: float | None
    end: float | None
    closed_at: float | None
    released_at: float | None
    detections: tuple[str, ...]
    strict: Scores
    true_bouts: int
    detected_bouts: int
    decisions: tuple[core.Decision, ...]
    answers: tuple[Answer, ...]
    release: str
    wish_to_free_s: float | None

    @property
    def duration_s(self) -> float | None:
        """The hug's length: perception's start to its end."""
        return None if self.start is None or self.end is None else self.end - self.start

    @property
    def lenient(self) -> tuple[int, int]:
        """(detections of the instructed gesture or hold, all detections): the paper's."""
        good = sum(d in (self.instructed, "hold") for d in self.detections)
        return good, len(self.detections)


def _between(times: Sequence[float], lo: float, hi: float) -> tuple[int, int]:
    return bisect.bisect_left(times, lo), bisect.bisect_right(times, hi)


def _contact_span(j: Journal, lo: float, hi: float) -> tuple[float | None, float | None]:
    """Perception's hug: the first contact-on after ``lo`` and the next contact-off."""
    start = end = None
    for t, on, taken in j.contacts:
        if t < lo or t > hi:
            continue
        if on and not taken and start is None:
            start = t
        elif not on and start is not None:
            end = t
            break
    return start, end


def _runs(labels: Sequence[str]) -> int:
    """Detected active gestures: runs of one non-hold label."""
    count, last = 0, "hold"
    for label in labels:
        if label not in ("hold", last):
            count += 1
        last = label
    return count


def _release(j: Journal, lo: float, hi: float) -> str:
    for s in j.states:
        if not lo <= s.t <= hi:
            continue
        leaving = s.state in (core.Phase.RELEASING, core.Phase.FAULT)
        if leaving or (s.state is core.Phase.IDLE and s.reason.startswith("released:")):
            return RELEASE_NAMES.get(s.reason, s.reason)
    return "none"


def _answers(
    runs: list[tuple[str, float, float]], decisions: Sequence[core.Decision], arms: list[ArmRecord]
) -> list[Answer]:
    out = []
    starts = [a for a in arms if a.kind == "gesture_started"]
    for gesture, onset, end in runs:
        d = next(
            (d for d in decisions if d.trigger_action == gesture and onset <= d.t <= end + LATE_S),
            None,
        )
        if d is None:
            out.append(Answer(gesture, onset, None, None, None))
            continue
        started = None
        if d.chosen != "hold":
            # the command goes out in the step the draw is made (its clock, not the sample's)
            started = next((a.t for a in starts if a.t >= d.t - DT), None)
        out.append(Answer(gesture, onset, d.t, d.chosen, started))
    return out


def hug_facts(session: Session, hug: HugOutcome, span_s: float) -> HugFacts:
    """The facts of one hug; ``span_s``: the classifier's window length in seconds."""
    j = session.robot.journal
    lo = hug.closed_at if hug.closed_at is not None else hug.started_at
    hi = hug.left_at if hug.left_at is not None else session.robot.now
    start, end = _contact_span(j, lo, hi)
    wt = [w.t for w in j.windows]
    a, b = _between(wt, start or lo, end or hi) if start is not None else (0, 0)
    windows = j.windows[a:b]
    chest = session.chest
    ca, cb = _between(chest.t, lo - span_s, hi)
    truth = TruthTimeline(np.asarray(chest.t[ca:cb]), chest.truth[ca:cb])
    strict = scores((truth.window_class(w.t, span_s), w.label) for w in windows)
    runs = truth.onsets()
    decisions = tuple(d for d in j.decisions if lo <= d.t <= hi)
    arms = [r for r in j.arms if lo <= r.t <= hi]
    wish, free = hug.wish_at, hug.free_at
    return HugFacts(
        user_id=session.participant.user_id,
        number=hug.number,
        phase=hug.plan.phase,
        instructed=hug.plan.instructed,
        leans_back=hug.plan.leans_back,
        outcome=hug.outcome,
        start=start,
        end=end,
        closed_at=hug.closed_at,
        released_at=hug.released_at,
        detections=tuple(w.label for w in windows),
        strict=strict,
        true_bouts=len(runs),
        detected_bouts=_runs([w.label for w in windows]),
        decisions=decisions,
        answers=tuple(_answers(runs, decisions, arms)),
        release=_release(j, lo, hi),
        wish_to_free_s=None if wish is None or free is None else max(free - wish, 0.0),
    )


def session_facts(session: Session, span_s: float) -> list[HugFacts]:
    return [hug_facts(session, hug, span_s) for hug in session.outcomes]
