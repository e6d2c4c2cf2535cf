"""Names shared by the touch model, the annotator and the corpus.

`Label` is the per-sample ground truth stored in arrays (small integer codes); `Action` is
what a simulated person does during one script segment. Two actions have no label of their
own: a body *shift* against the front chamber and a *re-grip* are both accidents during a
hold, so their truth label is `hold` even though a shift reads like a rub.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class Label(IntEnum):
    """Per-sample ground truth; `NONE` means no hands on the back chamber."""

    NONE = 0
    HOLD = 1
    RUB = 2
    PAT = 3
    SQUEEZE = 4
    SQUEEZE_RUB = 5
    SQUEEZE_PAT = 6

    @property
    def text(self) -> str:
        return LABEL_NAMES[self.value]

    @classmethod
    def from_text(cls, text: str) -> Label:
        return cls(LABEL_NAMES.index(text))


LABEL_NAMES: tuple[str, ...] = (
    "none",
    "hold",
    "rub",
    "pat",
    "squeeze",
    "squeeze-rub",
    "squeeze-pat",
)

ACTIVE_LABELS: frozenset[Label] = frozenset(
    {Label.RUB, Label.PAT, Label.SQUEEZE, Label.SQUEEZE_RUB, Label.SQUEEZE_PAT}
)


class Action(StrEnum):
    """What the person does during one segment of a `HugScript`."""

    IDLE = "idle"
    HOLD = "hold"
    RUB = "rub"
    PAT = "pat"
    SQUEEZE = "squeeze"
    SQUEEZE_RUB = "squeeze-rub"
    SQUEEZE_PAT = "squeeze-pat"
    SHIFT = "shift"
    REGRIP = "regrip"

    @property
    def label(self) -> Label:
        return _ACTION_LABEL[self]

    @property
    def has_contact(self) -> bool:
        """Hands on the back chamber for the whole segment."""
        return self not in (Action.IDLE, Action.REGRIP)

    @property
    def rubs(self) -> bool:
        return self in (Action.RUB, Action.SQUEEZE_RUB)

    @property
    def pats(self) -> bool:
        return self in (Action.PAT, Action.SQUEEZE_PAT)

    @property
    def squeezes(self) -> bool:
        return self in (Action.SQUEEZE, Action.SQUEEZE_RUB, Action.SQUEEZE_PAT)


_ACTION_LABEL: dict[Action, Label] = {
    Action.IDLE: Label.NONE,
    Action.HOLD: Label.HOLD,
    Action.RUB: Label.RUB,
    Action.PAT: Label.PAT,
    Action.SQUEEZE: Label.SQUEEZE,
    Action.SQUEEZE_RUB: Label.SQUEEZE_RUB,
    Action.SQUEEZE_PAT: Label.SQUEEZE_PAT,
    Action.SHIFT: Label.HOLD,
    Action.REGRIP: Label.HOLD,
}

INSTRUCTED_ACTIONS: tuple[Action, ...] = (Action.HOLD, Action.RUB, Action.PAT, Action.SQUEEZE)
"""The elicitation study's four instructed actions, in the paper's order."""


class RobotMotion(StrEnum):
    """Arm motions of the (Wizard-of-Oz) robot that the chamber also feels and hears."""

    EMBRACE = "embrace"
    RUB = "rub"
    PAT = "pat"
    SQUEEZE = "squeeze"
    OPEN = "open"


ROBOT_RESPONSES: tuple[str, ...] = ("hold", "rub", "pat", "squeeze")
"""The four robot responses of the elicitation study; `hold` means the arms stay still."""
