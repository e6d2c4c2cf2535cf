"""What the hug state machine hears: one small value per input, each stamped with its time.

``t`` is message time (seconds): the time of the message an event was made from, or the
shell's message clock for the events it makes up (Ticks, readiness). ``mapping.py`` makes
these from the bus messages; the core never sees a message.
"""

from __future__ import annotations

import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Final, Literal

from common.messages import ArmEventKind
from services.behavior import eq3
from services.behavior.eq3 import Gesture


@dataclass(frozen=True)
class ServicesReady:
    """Every service the behavior needs is alive and healthy (sent again after a recovery)."""

    t: float


@dataclass(frozen=True)
class ServiceLost:
    t: float
    name: str


@dataclass(frozen=True)
class UserSeen:
    """Vision's attended user. ``track_id`` names whom vision attends (None: not known, one
    person throughout); a new id is someone else, whose heights and walk start afresh."""

    t: float
    present: bool
    distance_m: float | None = None
    height_m: float | None = None
    approaching: bool = False
    in_personal_space: bool = False
    track_id: int | None = None


@dataclass(frozen=True)
class UserGone:
    t: float


@dataclass(frozen=True)
class ContactOn:
    """Perception: hands on the back chamber; ``has_baseline`` once its baseline is taken."""

    t: float
    has_baseline: bool = True


@dataclass(frozen=True)
class ContactOff:
    t: float


@dataclass(frozen=True)
class GestureDetected:
    t: float
    label: Gesture
    probabilities: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not eq3.is_gesture(self.label):
            raise ValueError(f"GestureDetected.label: {self.label!r} is not one of {eq3.GESTURES}")


@dataclass(frozen=True)
class ArmsReport:
    """What the arms service reported (an ArmEvent message). 'released' carries
    ``detail['reason']``: 'command' when it answers our release, anything else (e.g. 'torque')
    when the arms let go on their own. 'at_rest' counts only as the end of a release;
    'accepted' and the gesture events are informational."""

    t: float
    kind: ArmEventKind
    detail: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Tick:
    """Time passes; drives the timers. Send at 10 Hz or more, in the message time base."""

    t: float


@dataclass(frozen=True)
class StaleInput:
    """An input the shell alone can judge has gone bad (``which``: e.g. "chest", when the
    chest board's status says its data is unusable): the core lets go of anyone held."""

    t: float
    which: str


@dataclass(frozen=True)
class StatusSeen:
    """A service's ServiceStatus arrived: its worker still runs (every service sends one a
    second, from the worker that also handles its messages)."""

    t: float
    service: str


@dataclass(frozen=True)
class HeartbeatSeen:
    """A service's Heartbeat arrived: its logic processed data just now (perception sends one
    at up to 10 Hz while it classifies chest samples, so it also proves the chest streams)."""

    t: float
    service: str


WizardAction = Literal["rub", "pat", "squeeze", "squeeze_start", "squeeze_stop", "release"]
WIZARD_ACTIONS: Final[tuple[WizardAction, ...]] = typing.get_args(WizardAction)


@dataclass(frozen=True)
class WizardTrigger:
    """An operator's request (the WizardRequest message). 'rub', 'pat' and 'squeeze' are
    fixed-length gestures; 'squeeze_start'/'squeeze_stop' bracket a held squeeze; 'release'
    ends the hug, in any mode."""

    t: float
    action: WizardAction
    operator: str = ""


Event = (
    ServicesReady
    | ServiceLost
    | UserSeen
    | UserGone
    | ContactOn
    | ContactOff
    | GestureDetected
    | ArmsReport
    | Tick
    | StaleInput
    | StatusSeen
    | HeartbeatSeen
    | WizardTrigger
)
