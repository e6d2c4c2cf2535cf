"""What the hug state machine returns from a step: commands for the arms and the voice, and
records (state changes, decisions, answers to the operator). ``mapping.py`` turns each into
its bus message; the core never builds one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from common.messages import ArmCommandKind
from services.behavior.eq3 import Gesture
from services.behavior.events import WizardAction
from services.behavior.phases import Phase

DecisionMode = Literal["discrete", "modal", "layered", "proactive", "wizard"]
Param = float | str | None


@dataclass(frozen=True)
class MoveArms:
    """A request to the arms (published as an ArmCommand). 'gesture' is a fixed-length
    discrete gesture; 'squeeze_start'/'squeeze_stop' bracket the modal squeeze, held for as
    long as the user squeezes. 'release' is idempotent."""

    t: float
    kind: ArmCommandKind
    params: Mapping[str, Param] = field(default_factory=dict)


@dataclass(frozen=True)
class Say:
    t: float
    text: str


@dataclass(frozen=True)
class StateChanged:
    t: float
    state: Phase
    reason: str


@dataclass(frozen=True)
class Decision:
    """One Eq. 3 draw, published so a study can be analysed and replayed.

    ``index`` is the draw number n (generator ``Random(f"{seed}:{n}")``); ``draw`` the uniform
    number stacked against ``probabilities`` (in hold, rub, pat, squeeze order).
    """

    t: float
    trigger_action: Gesture
    probabilities: Mapping[Gesture, float]
    draw: float
    chosen: Gesture
    excluded: tuple[Gesture, ...]
    mode: DecisionMode
    index: int


@dataclass(frozen=True)
class Answer:
    """The answer to one operator request (for the operator and the log): carried out or
    refused, and why."""

    t: float
    action: WizardAction
    accepted: bool
    reason: str = ""


Command = MoveArms | Say | StateChanged | Decision | Answer
