"""Is a joint reading one the arm could have produced?

The controller trusts the driver's feedback with a person's body: a forged or corrupted
stream (a second publisher on the feedback key, a bridge reporting another arm, a bit flip)
would make it drive the real arm blind. Each reading is checked against the previous one of
the same arm and against what a JACO2 can do: joints 2 and 3 inside their mechanical range,
speeds and torques a JACO can report, and no jump between two readings larger than the
fastest joint could move in the time between them. A reading that fails is refused (never
used for control) and reported, and the controller treats it as a fault, which ends open.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from services.arms.limits import POSITION_RANGE_DEG, VELOCITY_LIMIT_DPS
from services.arms.motion import wrap_deg

RANGE_TOLERANCE_DEG = 5.0
"""A reading this far outside a joint's mechanical range is impossible, not just unusual."""
SPEED_FACTOR = 1.5
"""The JACO's firmware clamps commands to its limits; readings may overshoot a little."""
JUMP_MARGIN_DEG = 2.0
"""Sensor noise and quantisation allowed on top of the fastest motion between two readings."""
MAX_TORQUE_NM = 100.0
"""Far above what a JACO2 actuator can hold (30.5 Nm motor peak plus gearbox friction)."""
MIN_INTERVAL_S = 0.01
"""Readings that arrive bunched together still lie at least one driver period apart."""
RESTART_AFTER_S = 1.0
"""After a gap this long the arm may have moved anywhere (the driver opened it on its own):
the next reading starts a new track instead of being compared with the old one."""


@dataclass
class _Last:
    angles: np.ndarray[Any, Any]
    at_s: float


class PlausibilityCheck:
    """One per arm: ``check`` returns why a reading is impossible, or None (and keeps it)."""

    def __init__(self) -> None:
        self._last: _Last | None = None

    def check(
        self,
        angles_deg: np.ndarray[Any, Any],
        velocities_dps: np.ndarray[Any, Any],
        torques_nm: np.ndarray[Any, Any],
        at_s: float,
    ) -> str | None:
        why = _impossible(angles_deg, velocities_dps, torques_nm)
        if why is None and self._last is not None:
            gap = at_s - self._last.at_s
            if gap < RESTART_AFTER_S:
                why = _jump(self._last.angles, angles_deg, max(gap, MIN_INTERVAL_S))
        if why is None:
            self._last = _Last(np.array(angles_deg, dtype=np.float64), at_s)
        return why


def _impossible(
    angles: np.ndarray[Any, Any], velocities: np.ndarray[Any, Any], torques: np.ndarray[Any, Any]
) -> str | None:
    for joint, (lo, hi) in POSITION_RANGE_DEG.items():
        value = float(angles[joint])
        if not lo - RANGE_TOLERANCE_DEG <= value <= hi + RANGE_TOLERANCE_DEG:
            return f"joint {joint + 1} reads {value:.1f}°, outside its {lo:.0f}-{hi:.0f}° range"
    speed = np.abs(velocities) - SPEED_FACTOR * VELOCITY_LIMIT_DPS
    if (speed > 0).any():
        joint = int(np.argmax(speed))
        return f"joint {joint + 1} reads {float(velocities[joint]):.0f}°/s, faster than a JACO"
    if (np.abs(torques) > MAX_TORQUE_NM).any():
        joint = int(np.argmax(np.abs(torques)))
        return f"joint {joint + 1} reads {float(torques[joint]):.0f} Nm, more than a JACO holds"
    return None


def _jump(before: np.ndarray[Any, Any], after: np.ndarray[Any, Any], dt_s: float) -> str | None:
    moved = np.abs(wrap_deg(np.asarray(after, dtype=np.float64) - before))
    allowed = SPEED_FACTOR * VELOCITY_LIMIT_DPS * dt_s + JUMP_MARGIN_DEG
    over = moved - allowed
    if not (over > 0).any():
        return None
    joint = int(np.argmax(over))
    return (
        f"joint {joint + 1} jumped {float(moved[joint]):.1f}° in {dt_s * 1e3:.0f} ms "
        f"(the arm can move {float(allowed[joint]):.1f}°)"
    )
