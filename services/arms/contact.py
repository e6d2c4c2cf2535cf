"""Torque rules: the per-joint contact stop (moving average of readings) and the lean-back
release (single reading), both on the absolute torque the driver reports."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from services.arms.limits import INVOLVED, SHAPE, Pose, joint_label


class ContactStop:
    """Flags each involved joint once the mean of its last ``window`` readings passes its
    threshold (the paper's filter against single spurious spikes).

    Readings, not control ticks: the driver's latest reading stays "fresh" for a while, so a
    tick that finds no new reading from an arm adds nothing to that arm's window, and one
    spike seen on several ticks still counts once.
    """

    def __init__(self, thresholds: Pose, window: int) -> None:
        self.thresholds = thresholds
        self.window = window
        self._readings: tuple[deque[np.ndarray], ...] = tuple(
            deque(maxlen=window) for _ in range(SHAPE[0])
        )

    def clear(self) -> None:
        for readings in self._readings:
            readings.clear()

    def update(
        self, torques_nm: Pose, new: tuple[bool, ...] = (True, True)
    ) -> list[tuple[int, int, float]]:
        """Add the new readings (``new[arm]``: that arm's reading was not seen before);
        returns (arm, joint, mean torque) for every involved joint over its threshold now
        (the caller stops each one once)."""
        out = []
        for arm, readings in enumerate(self._readings):
            if new[arm]:
                readings.append(np.abs(torques_nm[arm]))
            if len(readings) < self.window:
                continue
            mean = np.mean(np.stack(readings), axis=0)
            out += [
                (a, j, float(mean[j]))
                for a, j in INVOLVED
                if a == arm and mean[j] > self.thresholds[a, j]
            ]
        return out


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


def lean_back(torques_nm: Pose, threshold_nm: Pose) -> LeanBack | None:
    """The joint furthest over its threshold on a single reading (no averaging, so a person
    who leans back is let go without delay), or None. ``threshold_nm`` is per joint."""
    over = np.abs(torques_nm) - threshold_nm
    if not (over > 0).any():
        return None
    flat = int(np.argmax(over))
    arm, joint = divmod(flat, SHAPE[1])
    return LeanBack(
        arm, joint, float(abs(torques_nm[arm, joint])), round(float(threshold_nm[arm, joint]), 2)
    )
