"""JACO2 6-DOF joint limits, as the vendor publishes them, and the checks every plan passes.

Arrays are (2, 6): row 0 the left arm, row 1 the right; columns Kinova's joints 1-6.
"""

from __future__ import annotations

from typing import Any

import numpy as np

ARMS = ("left", "right")
JOINTS = 6
SHAPE = (len(ARMS), JOINTS)
Pose = np.ndarray[Any, np.dtype[np.float64]]
"""A (2, 6) array of joint angles (or offsets, or velocities) in degrees."""

POSITION_RANGE_DEG: dict[int, tuple[float, float]] = {1: (47.0, 313.0), 2: (19.0, 341.0)}
"""Zero-based joint index → range; joints 1 and 4-6 (indices 0, 3-5) turn without end."""
VELOCITY_LIMIT_DPS = np.array([36.0, 36.0, 36.0, 48.0, 48.0, 48.0])
VELOCITY_LIMITS: Pose = np.tile(VELOCITY_LIMIT_DPS, (len(ARMS), 1))

SHOULDER, ELBOW = 1, 2
"""Zero-based indices of the involved joints: shoulder flexion (2) and elbow flexion (3)."""
LIFT = 0
"""Zero-based index of the shoulder lift (joint 1)."""
INVOLVED: tuple[tuple[int, int], ...] = tuple((a, j) for a in range(len(ARMS)) for j in (1, 2))
JOINT_NAMES = {0: "lift", 1: "shoulder", 2: "elbow", 3: "wrist1", 4: "wrist2", 5: "wrist3"}


def joint_label(arm: int, joint: int) -> str:
    """``left_shoulder`` (joint 2), ``right_elbow`` (joint 3) ..."""
    return f"{ARMS[arm]}_{JOINT_NAMES[joint]}"


def pose(values: Any) -> Pose:
    out = np.array(values, dtype=np.float64)
    if out.shape != SHAPE:
        raise ValueError(f"a pose is {SHAPE}, not {out.shape}")
    return out


def outside_limits(target: Pose, margin_deg: float, only: Any = None) -> str | None:
    """Why ``target`` cannot be commanded (the first joint out of range), or None; ``only``
    (a (2, 6) boolean mask) limits the check to the joints that move."""
    for joint, (lo, hi) in POSITION_RANGE_DEG.items():
        for arm in range(len(ARMS)):
            if only is not None and not only[arm, joint]:
                continue
            value = float(target[arm, joint])
            if not lo + margin_deg <= value <= hi - margin_deg:
                return (
                    f"{ARMS[arm]} joint {joint + 1} would go to {value:.1f}°, outside "
                    f"{lo + margin_deg:.0f}-{hi - margin_deg:.0f}°"
                )
    if not np.isfinite(target).all():
        return "a target angle is not a number"
    return None


def too_fast(peak_dps: Pose, what: str) -> str | None:
    """Why a planned motion breaks the velocity limits, or None."""
    over = np.abs(peak_dps) > VELOCITY_LIMITS + 1e-9
    if not over.any():
        return None
    arm, joint = (int(i) for i in np.argwhere(over)[0])
    return (
        f"{what} needs {abs(peak_dps[arm, joint]):.0f}°/s on {ARMS[arm]} joint {joint + 1}, "
        f"above its {VELOCITY_LIMITS[arm, joint]:.0f}°/s limit"
    )
