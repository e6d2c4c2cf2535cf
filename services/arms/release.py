"""Which joint torque lets the person go, now.

The paper opens the arms on one reading above 20 Nm, raised to 40 Nm "during gestures" so the
robot's own rub, pat or squeeze does not read as the user leaning back; its gestures are fixed
motions of about 2 s. Here the raised threshold is bounded the same way:

- a gesture's raised window lasts at most its motion (``gesture_s`` for rub, pat and the fixed
  squeeze; the ramp plus ``squeeze_settle_s`` for a held squeeze), and two raised windows are
  always at least ``raise_gap_s`` apart (a gesture that starts sooner after the last one is
  raised only from the end of that gap), so chained gestures never keep 40 Nm for longer
  than one gesture's motion, and the plain 20 Nm is checked between any two;
- during a held squeeze, once it has settled, the arms press harder than in a plain hold, so
  the threshold of each joint is the squeeze's own settled torque plus a share
  (``squeeze_margin_share``) of the margin the plain hug had on that joint (20 Nm minus its
  hold torque before the squeeze), kept between 20 and 40 Nm. The share is below one because a
  squeezing joint, already pushing near its motor's peak, reads less torque per newton of
  lean-back (in the simulation 0.12 against 0.15 Nm/N at the right shoulder): with it, leaning
  back out of a held squeeze takes no more force than out of a plain hug (docs/arms.md).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from services.arms.limits import SHAPE, Pose
from services.arms.settings import ArmsSettings

HISTORY_S = 0.2
"""Torques are averaged over this long to take a settled hold or squeeze torque."""


@dataclass(frozen=True)
class Window:
    start_s: float
    end_s: float

    def overlap(self, lo: float, hi: float) -> float:
        return max(0.0, min(self.end_s, hi) - max(self.start_s, lo))


class ReleaseThreshold:
    """Per-joint lean-back thresholds for the controller's holding phases."""

    def __init__(self, settings: ArmsSettings) -> None:
        self.s = settings
        self._history: deque[tuple[float, Pose]] = deque()
        self._windows: list[Window] = []
        self._plain_hold: Pose | None = None
        self._squeeze_settles_s: float | None = None
        self._squeeze_limit: Pose | None = None

    def clear(self) -> None:
        """The hug is over: everything back to the plain threshold."""
        self._history.clear()
        self.squeeze_ended()
        self._windows = self._windows[-1:]

    def note(self, now: float, torques_nm: Pose) -> None:
        """A torque reading (absolute values are kept)."""
        self._history.append((now, np.abs(torques_nm)))
        while self._history and self._history[0][0] < now - HISTORY_S:
            self._history.popleft()
        if self._squeeze_settles_s is not None and now >= self._squeeze_settles_s:
            self._squeeze_settles_s = None
            self._squeeze_limit = self._relative_limit(self._settled())

    def gesture_started(self, now: float, motion_s: float) -> None:
        self._grant(now, motion_s)

    def squeeze_started(self, now: float) -> None:
        """A held squeeze begins: remember the plain hold, raise while it tightens."""
        if self._plain_hold is None:
            self._plain_hold = self._settled()
        motion = self.s.squeeze_ramp_s + self.s.squeeze_settle_s
        self._squeeze_settles_s = now + motion
        self._squeeze_limit = None
        self._grant(now, motion)

    def squeeze_ended(self) -> None:
        self._plain_hold = None
        self._squeeze_settles_s = None
        self._squeeze_limit = None

    def limits(self, now: float) -> Pose:
        """The threshold of every joint at ``now``, Nm."""
        if any(w.start_s <= now < w.end_s for w in self._windows):
            return np.full(SHAPE, self.s.release_gesture_nm)
        if self._squeeze_limit is not None:
            return self._squeeze_limit.copy()
        return np.full(SHAPE, self.s.release_nm)

    def raised_s(self, lo: float, hi: float) -> float:
        """How long the threshold was raised between ``lo`` and ``hi``."""
        return sum(w.overlap(lo, hi) for w in self._windows)

    def _grant(self, now: float, want_s: float) -> None:
        start = now
        if self._windows:
            start = max(now, self._windows[-1].end_s + self.s.raise_gap_s)
        self._windows = self._windows[-1:]
        if now + want_s > start:
            self._windows.append(Window(start, now + want_s))

    def _settled(self) -> Pose:
        if not self._history:
            return np.zeros(SHAPE)
        out: Pose = np.mean(np.stack([t for _, t in self._history]), axis=0)
        return out

    def _relative_limit(self, squeeze: Pose) -> Pose:
        plain = self._plain_hold if self._plain_hold is not None else np.zeros(SHAPE)
        margin = self.s.squeeze_margin_share * np.maximum(self.s.release_nm - plain, 0.0)
        out: Pose = np.clip(squeeze + margin, self.s.release_nm, self.s.release_gesture_nm)
        return out
