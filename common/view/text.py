"""The text-log lines of the view: one short line per event, with its level."""

from __future__ import annotations

from typing import Final, Literal

from common.fields import Scalar
from common.messages import (
    GESTURES,
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    ContactEvent,
    Speech,
    WizardRequest,
)

Level = Literal["DEBUG", "INFO", "WARN", "ERROR"]
Line = tuple[Level, str]

_ARM_EVENT_LEVELS: Final[dict[str, Level]] = {"refused": "WARN", "fault": "ERROR"}


def _detail(detail: dict[str, Scalar]) -> str:
    return " ".join(f"{k}={_short(v)}" for k, v in detail.items())


def _short(value: Scalar) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def probabilities(values: tuple[float, ...]) -> str:
    """``hold .11 rub .22 pat .10 squeeze .57``."""
    return " ".join(
        f"{g} {p:.2f}".replace("0.", ".", 1) for g, p in zip(GESTURES, values, strict=True)
    )


def decision(m: BehaviorDecision) -> Line:
    excluded = f", without {'/'.join(m.excluded)}" if m.excluded else ""
    return (
        "INFO",
        f"decision #{m.index}: {m.trigger} -> {m.chosen} ({m.mode}{excluded}); "
        f"p: {probabilities(m.probabilities)}; draw {m.draw:.3f}",
    )


def state(m: BehaviorState) -> Line:
    return ("INFO", f"state {m.state}: {m.reason}" if m.reason else f"state {m.state}")


def speech(m: Speech) -> Line:
    return ("INFO", f'says "{m.text}"')


def arm_event(m: ArmEvent) -> Line:
    detail = _detail(m.detail)
    text = f"arms {m.kind} ({m.command_id})" + (f": {detail}" if detail else "")
    return (_ARM_EVENT_LEVELS.get(m.kind, "INFO"), text)


def arm_command(m: ArmCommand) -> Line:
    params = _detail(m.params)
    return ("DEBUG", f"{m.sender} commands {m.kind} ({m.id})" + (f": {params}" if params else ""))


def contact(m: ContactEvent) -> Line:
    if not m.on:
        return ("INFO", "contact off")
    base = f"; baseline {m.baseline_pa:.0f} Pa" if m.baseline_pa is not None else ""
    return ("INFO", f"contact on{base}")


def wizard(m: WizardRequest) -> Line:
    return ("INFO", f"wizard {m.operator or '?'}: {m.action}")


def alive(service: str, up: bool) -> Line:
    return ("INFO", f"{service} is up") if up else ("WARN", f"{service} is gone")
