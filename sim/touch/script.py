"""What a simulated person does during one recording, as a list of timed segments.

A script is approach-free: it starts a moment before the hands land on the back chamber and
ends a moment after they leave. Builders here shape the elicitation study's instructed hugs
(baseline hold of at least 150 samples, then the instructed action repeated with natural
pauses, then release) and free "natural" hugs for the endless simulator session.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.touch.labels import Action, RobotMotion
from sim.touch.person import Person

BASELINE_HOLD_S = (3.5, 4.8)
"""Holding before the first gesture: the paper's baseline is the first 150 samples (3.3 s)."""
ROBOT_GESTURE_S = 2.0
"""Every robot gesture takes about 2 s (paper, section 4)."""


@dataclass(frozen=True)
class Segment:
    action: Action
    duration_s: float


@dataclass(frozen=True)
class TimedSegment:
    action: Action
    start_s: float
    end_s: float


@dataclass(frozen=True)
class RobotMove:
    """An arm motion of the robot during the hug (motor hum, a little chamber pressure)."""

    motion: RobotMotion
    start_s: float
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


@dataclass(frozen=True)
class HugScript:
    segments: tuple[Segment, ...]
    robot: tuple[RobotMove, ...] = ()

    @property
    def duration_s(self) -> float:
        return float(sum(s.duration_s for s in self.segments))

    def timeline(self) -> tuple[TimedSegment, ...]:
        """Segments with start and end times, rounded to the board's milliseconds."""
        out: list[TimedSegment] = []
        now = 0.0
        for seg in self.segments:
            out.append(TimedSegment(seg.action, round(now, 3), round(now + seg.duration_s, 3)))
            now += seg.duration_s
        return tuple(out)


class _Builder:
    def __init__(self) -> None:
        self.segments: list[Segment] = []
        self.now = 0.0

    def add(self, action: Action, duration_s: float) -> None:
        if duration_s <= 0:
            return
        if self.segments and self.segments[-1].action is action:
            last = self.segments.pop()
            duration_s += last.duration_s
            self.now -= last.duration_s
        self.segments.append(Segment(action, float(duration_s)))
        self.now += duration_s


def _hold(b: _Builder, person: Person, rng: np.random.Generator, duration_s: float) -> None:
    """Hold, sometimes interrupted by a body shift against the front chamber."""
    p_shift = 1.0 - np.exp(-person.shift_rate_hz * duration_s)
    if duration_s >= 2.5 and rng.random() < p_shift:
        shift = min(float(rng.uniform(1.0, 2.0)), 0.5 * duration_s)
        before = float(rng.uniform(0.2, 0.8)) * (duration_s - shift)
        b.add(Action.HOLD, before)
        b.add(Action.SHIFT, shift)
        b.add(Action.HOLD, duration_s - shift - before)
    else:
        b.add(Action.HOLD, duration_s)


def _bout_duration(person: Person, action: Action, rng: np.random.Generator) -> float:
    c = person.continuity
    if action.squeezes:
        if person.single_squeeze:
            return float(rng.uniform(6.0, 10.0))
        return float(rng.uniform(2.0, 4.5)) * (1.0 + c)
    if action.pats:
        return float(rng.uniform(1.5, 4.0)) * (1.0 + 2.5 * c)
    return float(rng.uniform(2.0, 4.5)) * (1.0 + 2.0 * c)


def _pause(person: Person, rng: np.random.Generator) -> float:
    return float(rng.uniform(1.0, 3.5)) * (1.0 - 0.85 * person.continuity) + 0.3


def _bout(
    b: _Builder, person: Person, action: Action, duration_s: float, rng: np.random.Generator
) -> None:
    """One bout of a gesture; rubs and pats may carry an accidental squeeze in their middle."""
    combined = {Action.RUB: Action.SQUEEZE_RUB, Action.PAT: Action.SQUEEZE_PAT}.get(action)
    if combined is not None and duration_s > 1.5 and rng.random() < person.combine_prob:
        middle = float(rng.uniform(0.4, 0.7)) * duration_s
        before = float(rng.uniform(0.2, 0.8)) * (duration_s - middle)
        b.add(action, before)
        b.add(combined, middle)
        b.add(action, duration_s - middle - before)
    else:
        b.add(action, duration_s)


def _response_moves(
    starts: list[float], response: str, rng: np.random.Generator, contact_off: float
) -> list[RobotMove]:
    """The wizard triggers the assigned response shortly after each gesture starts."""
    if response == "hold":
        return []
    moves: list[RobotMove] = []
    free_at = 0.0
    for start in starts:
        begin = start + float(rng.uniform(0.6, 1.4))
        if begin < free_at or begin + ROBOT_GESTURE_S > contact_off:
            continue
        moves.append(RobotMove(RobotMotion(response), begin, ROBOT_GESTURE_S))
        free_at = begin + ROBOT_GESTURE_S + 0.5
    return moves


def instructed_hug_script(
    person: Person, action: Action, rng: np.random.Generator, response: str = "hold"
) -> HugScript:
    """One elicitation-study hug: the person performs `action` as often as they like."""
    if action not in (Action.HOLD, Action.RUB, Action.PAT, Action.SQUEEZE):
        raise ValueError(f"not an instructed action: {action}")
    b = _Builder()
    b.add(Action.IDLE, float(rng.uniform(0.6, 1.5)))
    contact_on = b.now
    b.add(Action.HOLD, float(rng.uniform(*BASELINE_HOLD_S)))
    end_at = b.now + float(rng.uniform(11.0, 21.0))
    starts: list[float] = []
    if action is Action.HOLD:
        count = int(rng.integers(1, 3))
        starts = sorted(float(x) for x in rng.uniform(b.now, end_at - 3.0, count))
        _hold(b, person, rng, end_at - b.now)
    else:
        while b.now < end_at - 1.5:
            if action is Action.SQUEEZE and person.single_squeeze and starts:
                break
            duration = min(_bout_duration(person, action, rng), end_at - b.now)
            if duration < 1.0:
                break
            if action is Action.SQUEEZE and rng.random() < person.regrip_prob:
                b.add(Action.REGRIP, float(rng.uniform(0.3, 0.9)))
            starts.append(b.now)
            _bout(b, person, action, duration, rng)
            _hold(b, person, rng, _pause(person, rng))
        _hold(b, person, rng, max(end_at - b.now, 0.0))
    b.add(Action.HOLD, float(rng.uniform(0.5, 1.5)))
    contact_off = b.now
    b.add(Action.IDLE, float(rng.uniform(1.0, 2.0)))
    closing = float(rng.uniform(2.0, 3.5))
    moves = [
        RobotMove(RobotMotion.EMBRACE, max(contact_on - float(rng.uniform(0.5, 1.5)), 0.0), closing)
    ]
    moves += _response_moves(starts, response, rng, contact_off)
    open_at = contact_off + float(rng.uniform(0.1, 0.4))
    moves.append(RobotMove(RobotMotion.OPEN, open_at, min(1.5, b.now - open_at)))
    return HugScript(tuple(b.segments), tuple(moves))


def natural_hug_script(
    person: Person, rng: np.random.Generator, bouts: int | None = None
) -> HugScript:
    """A free hug (validation phases 1 and 3): a few gestures of any kind, mostly holding.

    No robot motion is scripted: in the live simulator the behavior service answers.
    ``bouts``: how many gestures (None: Poisson, 2.5 on average).
    """
    b = _Builder()
    b.add(Action.IDLE, float(rng.uniform(0.3, 1.0)))
    b.add(Action.HOLD, float(rng.uniform(*BASELINE_HOLD_S)))
    choices = (Action.RUB, Action.PAT, Action.SQUEEZE)
    for _ in range(int(rng.poisson(2.5)) if bouts is None else bouts):
        action = choices[int(rng.choice(3, p=[0.3, 0.3, 0.4]))]
        if action is Action.SQUEEZE and rng.random() < person.regrip_prob:
            b.add(Action.REGRIP, float(rng.uniform(0.3, 0.9)))
        _bout(b, person, action, _bout_duration(person, action, rng), rng)
        _hold(b, person, rng, float(rng.uniform(1.0, 4.0)))
    _hold(b, person, rng, float(rng.uniform(1.0, 4.0)))
    b.add(Action.IDLE, float(rng.uniform(0.3, 1.0)))
    return HugScript(tuple(b.segments))


ONE_GESTURE_CHOICES: tuple[str, ...] = ("hold", "rub", "pat", "squeeze", "regrip")
"""What ``one_gesture_script`` can play: an instructed action, or a re-grip."""


def one_gesture_script(person: Person, what: str, rng: np.random.Generator) -> HugScript:
    """A short hug with one known thing in it, for end-to-end tests and demos: the baseline
    hold, then one bout of ``what`` (hold: nothing more; regrip: the hands leave the back for a
    moment and come back, which must not release), then holding, then hands off.

    The hold after the bout is long enough for the robot's proactive answer (1.5 s of hold)."""
    if what not in ONE_GESTURE_CHOICES:
        raise ValueError(f"not one of {', '.join(ONE_GESTURE_CHOICES)}: {what!r}")
    b = _Builder()
    b.add(Action.IDLE, float(rng.uniform(0.3, 0.6)))
    b.add(Action.HOLD, float(rng.uniform(*BASELINE_HOLD_S)))
    if what == "regrip":
        # off long enough for perception to say so (0.2 s), inside the 0.5 s re-grip guard
        b.add(Action.REGRIP, float(rng.uniform(0.35, 0.45)))
    elif what != "hold":
        action = Action(what)
        b.add(
            action,
            float(rng.uniform(2.5, 3.5)) if action.squeezes else float(rng.uniform(2.0, 3.0)),
        )
    b.add(Action.HOLD, float(rng.uniform(3.5, 4.5)))
    b.add(Action.IDLE, float(rng.uniform(0.3, 0.6)))
    return HugScript(tuple(b.segments))


def idle_script(duration_s: float) -> HugScript:
    """Nobody touching the chamber."""
    return HugScript((Segment(Action.IDLE, duration_s),))
