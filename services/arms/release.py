"""Which joint torque lets the person go, now.

The paper opens the arms on one reading above 20 Nm, raised to 40 Nm "during gestures" so the
robot's own rub, pat or squeeze does not read as the user leaning back. A flat 40 Nm needs a
lean of 240-380 N on the simulated torsos, twice what frees someone from a plain hug, and the
robot's own gestures never come near it: over the hold torque, across 0.8-1.2 m torsos at 1.5
and 1.9 m, a rub adds at most 2.5 Nm, a pat 7 Nm, a squeeze 15.5 Nm, and the plain threshold
already leaves about 15 Nm over the hold (docs/arms.md). So here the threshold follows the
motion:

- during a gesture's motion each joint's threshold is the plain 20 Nm plus that gesture's
  raise (``raise_rub_nm``, ``raise_pat_nm``, ``raise_squeeze_nm``: 2, 4 and 6 Nm, what keeps
  the gesture's own torque peak under the threshold with a margin) times how far the gesture
  is into its swing now: the size of its offset over the largest it reaches, taken over the
  last ``LAG_S`` (the torque follows the offset a little late). With them the robot's gestures
  never release anyone on 0.7-1.3 m torsos at 1.45-1.95 m, and a lean-back during one releases
  at 72-144 N against 90-136 N in a plain hug. No threshold is ever above the paper's 40 Nm
  (``release_gesture_nm``);
- a gesture's raised window lasts at most its motion (``gesture_s`` for rub, pat and the fixed
  squeeze; the ramp plus ``squeeze_settle_s`` for a held squeeze), and two raised windows are
  always at least ``raise_gap_s`` apart (a gesture that starts sooner after the last one is
  raised only from the end of that gap), so chained gestures never keep a raise for longer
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

from services.arms.gestures import OffsetTrack
from services.arms.limits import SHAPE, Pose
from services.arms.settings import ArmsSettings

HISTORY_S = 0.2
"""Torques are averaged over this long to take a settled hold or squeeze torque."""
LAG_S = 0.1
"""The torque of a gesture's press follows its offset this late, at most (the servo and the
soft torso): the raise at ``now`` is the largest over the last ``LAG_S``."""


@dataclass(frozen=True)
class Window:
    """A gesture's raised window: from ``start_s`` to ``end_s`` the threshold is raised by
    ``raise_nm`` times how far the gesture's ``track`` is into its swing."""

    start_s: float
    end_s: float
    track: OffsetTrack
    raise_nm: float
    peak_deg: float
    """The largest joint offset the track reaches (its full swing)."""

    @classmethod
    def of(cls, start_s: float, end_s: float, track: OffsetTrack, raise_nm: float) -> Window:
        peak = max(float(np.abs(w).max()) for w in track.waypoints())
        return cls(start_s, end_s, track, raise_nm, peak)

    def overlap(self, lo: float, hi: float) -> float:
        return max(0.0, min(self.end_s, hi) - max(self.start_s, lo))

    def raised_by(self, now: float) -> float:
        """How much this window raises the threshold at ``now``, Nm."""
        if not self.start_s <= now < self.end_s or self.peak_deg <= 0.0:
            return 0.0
        return self.raise_nm * max(self.swing(now - lag) for lag in (0.0, LAG_S / 2, LAG_S))

    def swing(self, at: float) -> float:
        """How far the gesture is into its swing at ``at``: its largest joint offset over the
        largest it ever reaches, 0..1."""
        offset = self.track.sample(max(at, self.track.started_s))[0]
        return float(np.abs(offset).max()) / self.peak_deg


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

    def gesture_started(self, now: float, motion_s: float, track: OffsetTrack) -> None:
        """A fixed gesture begins: the raise follows its ``track``'s motion."""
        self._grant(now, motion_s, track)

    def squeeze_started(self, now: float, track: OffsetTrack) -> None:
        """A held squeeze begins: remember the plain hold, raise while it tightens."""
        if self._plain_hold is None:
            self._plain_hold = self._settled()
        motion = self.s.squeeze_ramp_s + self.s.squeeze_settle_s
        self._squeeze_settles_s = now + motion
        self._squeeze_limit = None
        self._grant(now, motion, track)

    def squeeze_ended(self) -> None:
        self._plain_hold = None
        self._squeeze_settles_s = None
        self._squeeze_limit = None

    def limits(self, now: float) -> Pose:
        """The threshold of every joint at ``now``, Nm."""
        if self._squeeze_limit is not None:
            base = self._squeeze_limit
        else:
            base = np.full(SHAPE, self.s.release_nm)
        raised = max((w.raised_by(now) for w in self._windows), default=0.0)
        out: Pose = np.minimum(base + raised, self.s.release_gesture_nm)  # never over 40 Nm
        return out

    def raised_s(self, lo: float, hi: float) -> float:
        """How long the threshold was raised between ``lo`` and ``hi``."""
        return sum(w.overlap(lo, hi) for w in self._windows)

    def _grant(self, now: float, want_s: float, track: OffsetTrack) -> None:
        start = now
        if self._windows:
            start = max(now, self._windows[-1].end_s + self.s.raise_gap_s)
        self._windows = self._windows[-1:]
        if now + want_s > start:
            self._windows.append(Window.of(start, now + want_s, track, self.raise_of(track.name)))

    def raise_of(self, gesture: str) -> float:
        """A gesture's raise at the height of its swing, Nm (never past 40 Nm in all)."""
        by_name = {
            "rub": self.s.raise_rub_nm,
            "pat": self.s.raise_pat_nm,
            "squeeze": self.s.raise_squeeze_nm,
        }
        return min(by_name[gesture], self.s.release_gesture_nm - self.s.release_nm)

    def _settled(self) -> Pose:
        if not self._history:
            return np.zeros(SHAPE)
        out: Pose = np.mean(np.stack([t for _, t in self._history]), axis=0)
        return out

    def _relative_limit(self, squeeze: Pose) -> Pose:
        plain = self._plain_hold if self._plain_hold is not None else np.zeros(SHAPE)
        margin = self.s.squeeze_margin_share * np.maximum(self.s.release_nm - plain, 0.0)
        out: Pose = np.maximum(squeeze + margin, self.s.release_nm)  # ``limits`` caps at 40 Nm
        return out
