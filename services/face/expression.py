"""What the face shows, as pure functions: an expression per behavior state, where the eyes look.

The page draws five expressions; the behavior has more states than that, so the holding states
share one. A behavior that cannot be heard shows as a fault: a robot whose logic is gone must not
smile as if all were well. A latched emergency stop shows as a fault too, and says in words what
it needs: the people beside the robot must know that it waits for an operator, not for them.
"""

from __future__ import annotations

from typing import Final, Literal

from common.messages import UserObservation

Expression = Literal["idle", "inviting", "hugging", "releasing", "fault"]
EXPRESSIONS: Final[tuple[Expression, ...]] = ("idle", "inviting", "hugging", "releasing", "fault")
UNKNOWN: Final = "unknown"
"""The state shown before any behavior is heard, or once its liveliness token is gone."""

_BY_STATE: Final[dict[str, Expression]] = {
    "idle": "idle",
    "inviting": "inviting",
    "closing": "hugging",
    "embraced": "hugging",
    "hugging": "hugging",
    "robot_gesture": "hugging",
    "squeezing": "hugging",
    "releasing": "releasing",
    "fault": "fault",
    "stopped": "fault",
    UNKNOWN: "fault",
}
KNOWN_STATES: Final = frozenset(_BY_STATE)
"""The states this version draws on purpose (any other falls back to idle)."""
STOPPED_NOTICE: Final = "emergency stop — an operator must reset"
_NOTICES: Final[dict[str, str]] = {"stopped": STOPPED_NOTICE}


def expression_of(state: str) -> Expression:
    """The face for a behavior state; a state this version does not know looks calm (idle)."""
    return _BY_STATE.get(state, "idle")


def notice_of(state: str) -> str:
    """The words shown over the face in a state that waits for a person, else ''."""
    return _NOTICES.get(state, "")


def gaze_of(user: UserObservation, width: int, height: int) -> tuple[float, float] | None:
    """Where the pupils turn, each in -1..1, or None when nobody is attended.

    x: the camera looks out of the robot and the screen faces the same way, so a person on the
    right of the camera's image stands on the viewer's left of the screen: x is mirrored.
    y: the top of the person's box (their head): -1 the image's top, +1 its bottom.
    """
    if not user.present or user.bbox[2] <= 0 or user.bbox[3] <= 0:
        return None
    x, y, w, _h = user.bbox
    half_w, half_h = width / 2.0, height / 2.0
    gx = -((x + w / 2.0) - half_w) / half_w
    gy = (y - half_h) / half_h
    return _clip(gx), _clip(gy)


def _clip(v: float) -> float:
    return round(max(-1.0, min(1.0, v)), 3)
