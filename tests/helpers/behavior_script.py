"""A scripted hug for the behavior core's tests: realistic events that walk the state machine
to each phase, and small readers of what it returns."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

from services.behavior import eq3
from services.behavior.core import (
    ArmsReport,
    Command,
    ContactOn,
    Decision,
    Event,
    GestureDetected,
    HugMemory,
    HugRules,
    MoveArms,
    Phase,
    ServiceLost,
    ServicesReady,
    StaleInput,
    StateChanged,
    UserGone,
    UserSeen,
    initial_state,
    step,
)
from services.behavior.eq3 import GESTURES, Gesture, ResponseModel

PAPER = eq3.load_model()
HEIGHTS = (1.70, 1.74, 1.66, 1.72, 1.68, 1.71)
HUG_T = 10.0  # when the baseline arrives in the scripted hug


def model_with(**rows: tuple[float, float, float, float]) -> ResponseModel:
    """The paper's matrix with some rows replaced (hold, rub, pat, squeeze order)."""
    ratings = [rows.get(a, PAPER.ratings[i]) for i, a in enumerate(GESTURES)]
    return replace(PAPER, ratings=tuple(tuple(float(x) for x in r) for r in ratings))


ONLY_SQUEEZE = (0.0, 0.0, 0.0, 10.0)
ONLY_HOLD = (10.0, 0.0, 0.0, 0.0)
ONLY_RUB = (0.0, 10.0, 0.0, 0.0)
SQUEEZER = model_with(squeeze=ONLY_SQUEEZE)  # a squeeze is always answered by a squeeze


def feed(state: HugMemory, events: Iterable[Event]) -> tuple[HugMemory, tuple[Command, ...]]:
    out: list[Command] = []
    for event in events:
        state, cmds = step(state, event)
        out += cmds
    return state, tuple(out)


def arm(cmds: Sequence[Command], kind: str | None = None) -> list[MoveArms]:
    return [c for c in cmds if isinstance(c, MoveArms) and kind in (None, c.kind)]


def decisions(cmds: Sequence[Command]) -> list[Decision]:
    return [c for c in cmds if isinstance(c, Decision)]


def phases(cmds: Sequence[Command]) -> list[Phase]:
    return [c.state for c in cmds if isinstance(c, StateChanged)]


def released(cmds: Sequence[Command]) -> bool:
    return bool(arm(cmds, "release"))


def seen(
    t: float,
    *,
    height_m: float = 1.70,
    distance_m: float = 2.5,
    approaching: bool = False,
    in_personal_space: bool = True,
) -> UserSeen:
    """Vision's user; by default standing 2.5 m away, where the invitation finds them."""
    return UserSeen(t, True, distance_m, height_m, approaching, in_personal_space)


def detections(label: Gesture, t0: float, t1: float, dt: float = 0.2) -> list[GestureDetected]:
    """Perception output every ``dt`` from t0 to t1 inclusive (it runs at about 4.5 Hz)."""
    n = round((t1 - t0) / dt)
    return [GestureDetected(round(t0 + i * dt, 6), label) for i in range(n + 1)]


EMPTY = UserGone(0.5)  # a fresh behavior invites only once its personal space was seen empty
INVITE: list[Event] = [
    ServicesReady(0.0),
    EMPTY,
    *(seen(1.0 + 0.1 * i, height_m=h) for i, h in enumerate(HEIGHTS)),
]
APPROACH: list[Event] = [seen(2.0, approaching=True, distance_m=1.0, height_m=1.69)]
"""Invited at 2.5 m, then seen walking in, inside reach: consent in both modes."""
CLOSED: list[Event] = [ArmsReport(6.0, "closed")]
BASELINE: list[Event] = [ContactOn(7.0, has_baseline=False), ContactOn(HUG_T, has_baseline=True)]
SCRIPT: dict[Phase, list[Event]] = {
    Phase.IDLE: [ServicesReady(0.0), EMPTY],
    Phase.INVITING: INVITE,
    Phase.CLOSING: INVITE + APPROACH,
    Phase.EMBRACED: INVITE + APPROACH + CLOSED,
    Phase.HUGGING: INVITE + APPROACH + CLOSED + BASELINE,
}
_MORE: dict[Phase, tuple[Phase, list[Event]]] = {
    Phase.ROBOT_GESTURE: (Phase.HUGGING, [GestureDetected(HUG_T + 0.2, "rub")]),
    Phase.SQUEEZING: (Phase.HUGGING, [GestureDetected(HUG_T + 0.2, "squeeze")]),
    Phase.RELEASING: (Phase.HUGGING, [StaleInput(HUG_T + 0.2, "chest")]),
    Phase.FAULT: (Phase.HUGGING, [ServiceLost(HUG_T + 0.2, "perception")]),
    Phase.STOPPED: (Phase.HUGGING, [ArmsReport(HUG_T + 0.2, "stopped", {"by": "console"})]),
}


def reach(
    phase: Phase,
    settings: HugRules | None = None,
    model: ResponseModel = SQUEEZER,
    seed: int = 0,
) -> HugMemory:
    """A state in ``phase`` reached by a realistic event sequence (SQUEEZING needs a model
    that answers a squeeze with a squeeze, as the default SQUEEZER does)."""
    base, more = _MORE.get(phase, (phase, []))
    state, _ = feed(initial_state(model, settings, seed), [*SCRIPT[base], *more])
    assert state.phase is phase
    return state


def hugging(
    settings: HugRules | None = None, model: ResponseModel = PAPER, seed: int = 0
) -> HugMemory:
    return reach(Phase.HUGGING, settings, model, seed)
