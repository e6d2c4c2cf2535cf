"""The phases of the hug (the nodes of the paper's state diagram) and the sets the rules use."""

from __future__ import annotations

import enum
from typing import Final


class Phase(enum.StrEnum):
    IDLE = "idle"
    INVITING = "inviting"
    CLOSING = "closing"
    EMBRACED = "embraced"
    HUGGING = "hugging"
    ROBOT_GESTURE = "robot_gesture"
    SQUEEZING = "squeezing"
    RELEASING = "releasing"
    FAULT = "fault"
    STOPPED = "stopped"
    """The arms' emergency stop is latched: nothing is sent until an operator resets it."""


HOLDING: Final = frozenset(
    {Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING, Phase.ROBOT_GESTURE, Phase.SQUEEZING}
)
"""Phases in which the arms are around (or closing on) a person."""
IN_HUG: Final = frozenset({Phase.HUGGING, Phase.ROBOT_GESTURE, Phase.SQUEEZING})
"""Phases after the baseline, in which gestures are answered and inputs must stay fresh."""
