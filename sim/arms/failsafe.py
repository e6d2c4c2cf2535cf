"""The arm driver's own fail-safe: a driver that hears no command opens the arms by itself.

This is the driver side of the safe state (docs/arms.md, "The driver contract"). The
controller is the one that knows about people, but it can crash, freeze or lose its link;
the driver sits next to the motors and needs nothing but its own joint readings. Commands
silent for ``HOLD_AFTER_S``: stand still, as the JACO does when its velocity stream stops.
Silent for ``OPEN_AFTER_S``: any raised arm whose shoulder or elbow flexion is further in
than the hug request pose opens those joints, at ``OPEN_DPS``, to that pose, and holds.
Arms hanging at the robot's sides are around nobody and do not move.
"""

from __future__ import annotations

from typing import Any

import numpy as np

HOLD_AFTER_S = 0.05
OPEN_AFTER_S = 0.3
"""Three times the longest scheduler hiccup seen on a busy machine; short next to a hug."""
OPEN_DPS = 36.0
"""The JACO's top speed of joints 2 and 3, as the controller's own release clears a person:
no faster than anything it commands itself, and no slower than what frees someone soonest."""
GAIN_PER_S = 4.0
"""Slows the last degrees so each joint settles on the open pose without overshoot."""

OPEN_LEFT_DEG = {1: 245.0, 2: 160.0}
"""Shoulder flexion (joint 2) and elbow flexion (joint 3) of the hug request pose, left arm."""
INWARD_LEFT = {1: 1.0, 2: -1.0}
"""The sign of an inward (closing) motion of those joints on the left arm."""
REST_LIFT_LEFT_DEG = 90.0
RAISED_DEG = 20.0
"""An arm lifted this far above hanging may be around a person."""


def open_velocity(arm: int, angles_deg: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Joint velocities (deg/s) that open arm ``arm`` (0 left, 1 right) from ``angles_deg``."""
    mirror = 1.0 if arm == 0 else -1.0
    out = np.zeros(6)
    lift = float(angles_deg[0]) if arm == 0 else 360.0 - float(angles_deg[0])
    raised = ((lift - REST_LIFT_LEFT_DEG + 180.0) % 360.0) - 180.0 > RAISED_DEG
    if not raised:
        return out
    for joint, open_left in OPEN_LEFT_DEG.items():
        target = open_left if arm == 0 else 360.0 - open_left
        inward = (float(angles_deg[joint]) - target) * INWARD_LEFT[joint] * mirror
        if inward > 0:
            out[joint] = -INWARD_LEFT[joint] * mirror * min(OPEN_DPS, GAIN_PER_S * inward)
    return out


def driver_velocity(
    arm: int,
    commanded_dps: np.ndarray[Any, Any] | None,
    silent_s: float,
    angles_deg: np.ndarray[Any, Any],
) -> tuple[np.ndarray[Any, Any], str]:
    """What the driver applies to one arm, and its mode: 'command', 'hold' (standing still:
    no command, or nothing left to open) or 'open' (opening by itself)."""
    if commanded_dps is not None and silent_s <= HOLD_AFTER_S:
        return commanded_dps, "command"
    opening = open_velocity(arm, angles_deg) if silent_s >= OPEN_AFTER_S else np.zeros(6)
    return opening, "open" if opening.any() else "hold"
