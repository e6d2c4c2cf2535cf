"""Which frame times the vision core may use: newer than the last one, and self-healing.

A frame older than the newest used is dropped (``out_of_order``). But the newest might itself
be wrong — one frame stamped far in the future once made every later frame "old" for good —
so a run of ``reanchor_frames`` frames in a row that are older than the newest, yet in order
among themselves, is taken as the real time line and re-anchors on it. Optionally a frame
stamped further than ``max_skew_s`` from the receiver's wall clock is refused outright
(``clock_skew``); the caller passes ``now`` only when that check makes sense (not for a
recording, which replays the times it was made at).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Verdict = Literal["newer", "reanchor", "out_of_order", "clock_skew"]


@dataclass
class FrameOrder:
    reanchor_frames: int = 5
    max_skew_s: float = 0.0  # 0: no wall-clock check
    newest: float | None = None
    reanchors: int = 0
    _run: int = 0  # old frames in a row, each after the one before
    _run_last: float | None = None

    def check(self, t: float, now: float | None = None) -> Verdict:
        """What to do with a frame stamped ``t`` that arrived at wall-clock ``now``. Old frames
        are counted here; the newest time moves only in :meth:`use`, once the frame has passed
        the content checks too."""
        if now is not None and self.max_skew_s > 0 and abs(t - now) > self.max_skew_s:
            return "clock_skew"
        if self.newest is None or t > self.newest:
            return "newer"
        if self._run_last is not None and t <= self._run_last:
            self._run = 0  # not in order with the old frames before it: start again
        self._run += 1
        self._run_last = t
        return "reanchor" if self._run >= self.reanchor_frames else "out_of_order"

    def use(self, t: float, verdict: Verdict) -> None:
        """The frame checked as ``verdict`` was used: ``t`` is the newest now."""
        if verdict == "reanchor":
            self.reanchors += 1
        self.newest = t
        self._run, self._run_last = 0, None
