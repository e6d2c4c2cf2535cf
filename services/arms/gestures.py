"""The robot's intra-hug gestures as timed joint offsets from the embrace pose (paper §4).

Each gesture is a chain of minimum-jerk (quintic) segments between offset waypoints, so it
starts and ends at rest with zero acceleration and never jerks; offsets of gestures running
together add up (a rub or pat layered on a held squeeze). The paper moves "at the robot's
maximum speed, yielding fixed-duration gestures that last approximately 2 seconds"; here
each fixed gesture lasts exactly ``gesture_s`` and a plan that would exceed a joint's velocity
limit is refused instead of slowed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.arms.limits import ELBOW, LIFT, SHAPE, SHOULDER, Pose
from services.arms.poses import INWARD, UP

GESTURE_NAMES = ("rub", "pat", "squeeze")
PEAK_SPEED = 1.875
"""Peak velocity of a minimum-jerk segment, in units of its mean velocity."""


def _min_jerk(tau: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration of the unit quintic at phase ``tau`` in [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return (
        10 * t**3 - 15 * t**4 + 6 * t**5,
        30 * t**2 - 60 * t**3 + 30 * t**4,
        60 * t - 180 * t**2 + 120 * t**3,
    )


@dataclass(frozen=True)
class Segment:
    start_s: float
    duration_s: float
    start: Pose
    end: Pose


@dataclass
class OffsetTrack:
    """A gesture in time: offsets (degrees) added to the embrace pose.

    A modal track (the held squeeze) stays at its last offset after its segments end, until
    ``ease_off`` appends the way back.
    """

    name: str
    segments: list[Segment]
    modal: bool = False
    started_s: float = 0.0
    easing: bool = field(default=False)

    @property
    def end_s(self) -> float:
        last = self.segments[-1]
        return last.start_s + last.duration_s

    def finished(self, now: float) -> bool:
        return (not self.modal or self.easing) and now >= self.end_s

    def sample(self, now: float) -> tuple[Pose, Pose, Pose]:
        """Offset (deg), its velocity (deg/s) and acceleration (deg/s²) at ``now``."""
        seg = self.segments[-1]
        for candidate in self.segments:
            if now < candidate.start_s + candidate.duration_s:
                seg = candidate
                break
        tau = (now - seg.start_s) / seg.duration_s
        s, ds, dds = _min_jerk(tau)
        if tau >= 1.0:
            ds = dds = 0.0
        delta = seg.end - seg.start
        return (
            seg.start + s * delta,
            ds * delta / seg.duration_s,
            dds * delta / seg.duration_s**2,
        )

    def waypoints(self) -> list[Pose]:
        return [self.segments[0].start] + [seg.end for seg in self.segments]

    def peak_speed(self) -> Pose:
        """The largest velocity any joint reaches in this track, deg/s."""
        peak = np.zeros(SHAPE)
        for seg in self.segments:
            peak = np.maximum(peak, PEAK_SPEED * np.abs(seg.end - seg.start) / seg.duration_s)
        return peak

    def ease_off(self, now: float, ramp_s: float) -> None:
        """End a held squeeze: from wherever it is now, back to zero offset in ``ramp_s``."""
        here = self.sample(now)[0]
        self.segments = [Segment(now, ramp_s, here, np.zeros(SHAPE))]
        self.easing = True


def _chain(name: str, now: float, offsets: list[Pose], durations: list[float]) -> OffsetTrack:
    segments = []
    start = now
    previous = np.zeros(SHAPE)
    for offset, duration in zip(offsets, durations, strict=True):
        segments.append(Segment(start, duration, previous, offset))
        start += duration
        previous = offset
    return OffsetTrack(name, segments, started_s=now)


def _on(joint_arm: tuple[int, int], value: float) -> Pose:
    out = np.zeros(SHAPE)
    out[joint_arm] = value
    return out


def rub(now: float, duration_s: float) -> OffsetTrack:
    """Left shoulder lift 3° up and back, twice."""
    up = _on((0, LIFT), 3.0 * UP[0, LIFT])
    rest = np.zeros(SHAPE)
    return _chain("rub", now, [up, rest, up, rest], [duration_s / 4] * 4)


def pat(now: float, duration_s: float) -> OffsetTrack:
    """Left elbow flexion +3° then -6°, twice, then back (offsets +3, -3, +3, -3, 0).

    Segment times go with the square root of their length (equal peak acceleration), so the
    6° swings are not rushed next to the 3° ones.
    """
    values = [3.0, -3.0, 3.0, -3.0, 0.0]
    offsets = [_on((0, ELBOW), v) for v in values]
    steps = np.abs(np.diff([0.0, *values]))
    weights = np.sqrt(steps)
    durations = [float(w) * duration_s / float(weights.sum()) for w in weights]
    return _chain("pat", now, offsets, durations)


def squeeze_offset() -> Pose:
    """Both shoulder flexion joints 1° inward and both elbow flexion joints 3° inward."""
    out = np.zeros(SHAPE)
    out[:, SHOULDER] = 1.0
    out[:, ELBOW] = 3.0
    result: Pose = out * INWARD
    return result


def squeeze(now: float, duration_s: float) -> OffsetTrack:
    """The fixed-length squeeze: tighten, hold a moment, ease off."""
    tight = squeeze_offset()
    parts = [0.35 * duration_s, 0.3 * duration_s, 0.35 * duration_s]
    return _chain("squeeze", now, [tight, tight, np.zeros(SHAPE)], parts)


def held_squeeze(now: float, ramp_s: float) -> OffsetTrack:
    """The modal squeeze: tighten in ``ramp_s`` and hold until eased off."""
    track = _chain("squeeze", now, [squeeze_offset()], [ramp_s])
    track.modal = True
    return track


def fixed(name: str, now: float, duration_s: float) -> OffsetTrack:
    if name == "rub":
        return rub(now, duration_s)
    if name == "pat":
        return pat(now, duration_s)
    if name == "squeeze":
        return squeeze(now, duration_s)
    raise ValueError(f"unknown gesture {name!r}; the arms know {', '.join(GESTURE_NAMES)}")


def total(tracks: list[OffsetTrack], now: float) -> tuple[Pose, Pose, Pose]:
    """Sum of every running track's offset, velocity and acceleration."""
    p, v, a = np.zeros(SHAPE), np.zeros(SHAPE), np.zeros(SHAPE)
    for track in tracks:
        tp, tv, ta = track.sample(now)
        p, v, a = p + tp, v + tv, a + ta
    return p, v, a


def extremes(tracks: list[OffsetTrack]) -> tuple[Pose, Pose]:
    """Per joint, the lowest and highest offset the tracks can add up to."""
    lo, hi = np.zeros(SHAPE), np.zeros(SHAPE)
    for track in tracks:
        stack = np.stack(track.waypoints())
        lo, hi = lo + stack.min(axis=0), hi + stack.max(axis=0)
    return lo, hi
