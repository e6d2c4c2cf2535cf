"""Torque rules: the per-joint contact stop (moving average) and the lean-back release (single
reading), both on the absolute torque the driver reports."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from services.arms.limits import INVOLVED, SHAPE, Pose, joint_label


class ContactStop:
    """Flags each involved joint once the mean of its last ``window`` readings passes its
    threshold (the paper's filter against single spurious spikes)."""

    def __init__(self, thresholds: Pose, window: int) -> None:
        self.thresholds = thresholds
        self.window = window
        self._readings: deque[Pose] = deque(maxlen=window)

    def clear(self) -> None:
        self._readings.clear()

    def update(self, torques_nm: Pose) -> list[tuple[int, int, float]]:
        """Add one reading; returns (arm, joint, mean torque) for every involved joint over
        its threshold now (the caller stops each one once)."""
        self._readings.append(np.abs(torques_nm))
        if len(self._readings) < self.window:
            return []
        mean = np.mean(np.stack(self._readings), axis=0)
        return [
            (a, j, float(mean[a, j])) for a, j in INVOLVED if mean[a, j] > self.thresholds[a, j]
        ]


@dataclass(frozen=True)
class LeanBack:
    arm: int
    joint: int
    torque_nm: float
    threshold_nm: float

    def detail(self) -> dict[str, float | str]:
        return {
            "joint": joint_label(self.arm, self.joint),
            "torque_nm": round(self.torque_nm, 2),
            "threshold_nm": self.threshold_nm,
        }


def lean_back(torques_nm: Pose, threshold_nm: float) -> LeanBack | None:
    """The first joint whose single reading is above ``threshold_nm`` (no averaging, so a
    person who leans back is let go without delay), or None."""
    over = np.abs(torques_nm) > threshold_nm
    if not over.any():
        return None
    flat = int(np.argmax(np.where(over, np.abs(torques_nm), -1.0)))
    arm, joint = divmod(flat, SHAPE[1])
    return LeanBack(arm, joint, float(abs(torques_nm[arm, joint])), threshold_nm)
