"""How loud each of the shell's log lines is, and their structured fields (pure)."""

from __future__ import annotations

import logging
from typing import Any

from services.behavior import core


def state_level(c: core.StateChanged) -> int:
    """A release the arms never answered is an error; any other fault is a warning."""
    if c.state is not core.Phase.FAULT:
        return logging.INFO
    return logging.ERROR if c.reason == core.RELEASE_UNACKNOWLEDGED else logging.WARNING


def command_level(c: core.MoveArms, phase: core.Phase) -> int:
    """A re-sent release: a warning while the arms have not answered yet; in the fault state
    (already reported loudly, re-sent every second) only a debug line."""
    if "retry" not in c.params:
        return logging.INFO
    return logging.DEBUG if phase is core.Phase.FAULT else logging.WARNING


def fields(**values: Any) -> dict[str, dict[str, Any]]:
    """The ``extra`` of a log call: the values that are set, as the line's fields."""
    return {"fields": {k: v for k, v in values.items() if v is not None}}
