"""Tracks of people over frames, their speed toward the robot, and their approach.

Association is greedy nearest-neighbour on the floor position (lateral x, depth z), each track
predicted forward by its own velocity, within ``track_gate_m``. Depth separates people at
different distances even when their images overlap, so a passer-by behind the user keeps their
own track (and, farther away, never takes the user's).

Speed is the least-squares slope of depth over the last ``speed_window_s`` (on message time),
positive toward the camera. A track is *approaching* once that speed has been above
``approach_speed_mps`` for ``approach_frames`` frames in a row, and stops approaching when it
drops below ``release_speed_mps``. The regression lags the walk by about half its window, and
the frames add 0.1-0.2 s: on the simulator a 1 m/s walk-in is flagged 0.23-0.27 s after it
starts at 30 fps and 0.33 s at 15 fps (docs/vision.md). When frames come slower than the
window allows (a loaded machine drops frames: 3-6 fps were seen), the slope is taken over the
last ``SPEED_MIN_FRAMES`` frames instead, as long as they are younger than
``SPEED_HISTORY_MAX_S``: a walk-in is then seen later, but it is seen.

Beyond the paper (``paper_mode = false``, the default):

- A track's velocity is *known* once its slope has enough frames and time span. Until then its
  speeds read 0 whatever it does, so it can neither approach nor take attention: a passer-by
  otherwise took the user's place on their second frame, sideways speed still 0.
- A track moving mostly sideways (``|vx| > passing_speed_mps`` and ``> passer_ratio`` times its
  speed toward the camera) is a *passer*: never approaching, never taking attention from the
  attended person (and attended only when nobody else is in the cone).
- *Approaching* is a sustained fall of distance: ``approach_fall_m`` over the last
  ``approach_window_s``, still coming closer (speed ≥ ``release_speed_mps``), not a passer.
  A step (0.2 m) and standing sway are not an approach; a 0.2 m/s walker is (0.3 m in 1.5 s).
  The paper's rule (speed ≥ ``approach_speed_mps`` for ``approach_frames`` frames) saw neither
  difference: a step at 1 m/s was an approach, a 0.25 m/s walk never.
- Frames that show part of a person (occlusion.py: behind someone nearer, narrower than the
  track's usual width, cut by the image's side edge) move the track but never add to its
  height; side-edge frames do not enter the slopes either (their centre and depth are the
  visible slice's, so a person entering the image read as approaching).
- Attention is a cone (``attention_half_angle_deg``, never narrower than
  ``attention_min_half_width_m``) instead of a 1 m band: a user 30° off axis at 2.5 m is
  1.25 m to the side.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Final

from services.vision.height import HeightAverage
from services.vision.occlusion import CLEAR, NARROW_SHARE, Sight
from services.vision.segment import Detection
from services.vision.settings import VisionSettings

SPEED_MIN_FRAMES: Final = 3
"""A slope needs at least this many frames, even when they span more than the window."""
SPEED_HISTORY_MAX_S: Final = 1.5
"""Frames older than this never enter the slope (a stale frame would drag it)."""
GATE_WALK_MPS: Final = 2.5
"""A brisk walk: the gate of a track unseen for a while grows at this speed."""
WIDTH_RATE: Final = 0.2
"""A track's usual width follows its whole sightings at this rate per frame (a stride and a
swinging arm change it from frame to frame)."""


@dataclass
class Track:
    id: int
    x_m: float
    z_m: float
    first_t: float
    last_t: float
    heights: HeightAverage
    detection: Detection
    hits: int = 1
    history: deque[tuple[float, float, float]] = field(default_factory=deque)
    speed_mps: float = 0.0  # toward the camera
    vx_mps: float = 0.0
    approach_run: int = 0
    approaching: bool = False
    in_personal_space: bool = False
    seen_now: bool = True
    velocity_known: bool = False
    passer: bool = False
    width_m: float = 0.0  # usual width over whole sightings (0: none yet)
    path: deque[tuple[float, float]] = field(default_factory=deque)  # (t, z) for the fall

    def predict(self, t: float) -> tuple[float, float]:
        dt = t - self.last_t
        return self.x_m + self.vx_mps * dt, self.z_m - self.speed_mps * dt


def _slope(points: list[tuple[float, float]]) -> float:
    n = len(points)
    mt = sum(p[0] for p in points) / n
    mv = sum(p[1] for p in points) / n
    den = sum((p[0] - mt) ** 2 for p in points)
    if den <= 0:
        return 0.0
    return sum((p[0] - mt) * (p[1] - mv) for p in points) / den


class Tracker:
    def __init__(self, settings: VisionSettings) -> None:
        self.s = settings
        self.tracks: list[Track] = []
        self._next_id = 1

    def clear(self) -> None:
        """Forget every track (time went back); ids keep counting, never reused."""
        self.tracks = []

    def update(
        self,
        t: float,
        detections: tuple[Detection, ...],
        heights: list[float | None],
        seen: list[Sight] | None = None,
    ) -> None:
        """One frame's detections (their single height estimates, and how completely each shows
        its person: all whole when not given) at message time t."""
        sight = seen if seen is not None else [CLEAR] * len(detections)
        for tr in self.tracks:
            tr.seen_now = False
        pairs = sorted(
            (math.dist(tr.predict(t), (d.x_m, d.distance_m)), ti, di)
            for ti, tr in enumerate(self.tracks)
            for di, d in enumerate(detections)
        )
        used_t: set[int] = set()
        used_d: set[int] = set()
        for cost, ti, di in pairs:
            if cost > self._gate(self.tracks[ti], t) or ti in used_t or di in used_d:
                continue
            used_t.add(ti)
            used_d.add(di)
            self._observe(self.tracks[ti], t, detections[di], heights[di], sight[di])
        for di, d in enumerate(detections):
            if di not in used_d:
                self._start(t, d, heights[di], sight[di])
        self.tracks = [tr for tr in self.tracks if t - tr.last_t <= self.s.track_timeout_s]

    def _gate(self, tr: Track, t: float) -> float:
        """How far from its prediction a track may be found: ``track_gate_m`` per frame, or
        as far as a brisk walker goes since the track was last seen, when frames come slowly
        (a loaded machine); a walk-in would otherwise break into new tracks, never approaching."""
        return max(self.s.track_gate_m, GATE_WALK_MPS * (t - tr.last_t))

    def _start(self, t: float, d: Detection, height: float | None, sight: Sight) -> None:
        tr = Track(
            id=self._next_id,
            x_m=d.x_m,
            z_m=d.distance_m,
            first_t=t,
            last_t=t,
            heights=HeightAverage(self.s.height_samples),
            detection=d,
        )
        self._next_id += 1
        self._remember(tr, t, d, height, sight)
        tr.in_personal_space = d.distance_m <= self.s.personal_space_m
        self.tracks.append(tr)

    def _remember(
        self, tr: Track, t: float, d: Detection, height: float | None, sight: Sight
    ) -> None:
        """What a sighting adds to the track's height, width and motion histories."""
        if self.s.paper_mode:
            tr.heights.add(height)
            tr.history.append((t, d.x_m, d.distance_m))
            return
        narrow = tr.width_m > 0 and d.width_m < NARROW_SHARE * tr.width_m
        if sight.whole and not narrow:
            tr.heights.add(height)
        if sight.whole and d.width_m > 0:
            tr.width_m = (
                d.width_m if tr.width_m <= 0 else tr.width_m + WIDTH_RATE * (d.width_m - tr.width_m)
            )
        if not sight.at_border:
            tr.history.append((t, d.x_m, d.distance_m))
            tr.path.append((t, d.distance_m))
        while tr.path and tr.path[0][0] < t - self.s.approach_window_s:
            tr.path.popleft()

    def _observe(
        self, tr: Track, t: float, d: Detection, height: float | None, sight: Sight
    ) -> None:
        s = self.s
        tr.seen_now = True
        tr.hits += 1
        tr.x_m, tr.z_m, tr.last_t, tr.detection = d.x_m, d.distance_m, t, d
        self._remember(tr, t, d, height, sight)
        while tr.history and (
            tr.history[0][0] < t - SPEED_HISTORY_MAX_S
            or (len(tr.history) > SPEED_MIN_FRAMES and tr.history[0][0] < t - s.speed_window_s)
        ):
            tr.history.popleft()
        span = tr.history[-1][0] - tr.history[0][0] if tr.history else 0.0
        if len(tr.history) >= SPEED_MIN_FRAMES and span >= 0.5 * s.speed_window_s:
            tr.speed_mps = -_slope([(p[0], p[2]) for p in tr.history])
            tr.vx_mps = _slope([(p[0], p[1]) for p in tr.history])
            tr.velocity_known = True
        if s.paper_mode:
            _paper_approach(tr, s)
        else:
            _approach(tr, s)
        limit = s.personal_space_m + (s.personal_space_hysteresis_m if tr.in_personal_space else 0)
        tr.in_personal_space = d.distance_m <= limit


def _paper_approach(tr: Track, s: VisionSettings) -> None:
    """v3.0: a speed above the threshold for a few frames in a row, whatever came before."""
    tr.approach_run = tr.approach_run + 1 if tr.speed_mps >= s.approach_speed_mps else 0
    if not tr.approaching and tr.approach_run >= s.approach_frames:
        tr.approaching = True
    elif tr.approaching and tr.speed_mps < s.release_speed_mps:
        tr.approaching = False


def _approach(tr: Track, s: VisionSettings) -> None:
    """A sustained fall of distance, still under way, toward the robot rather than across."""
    tr.passer = tr.velocity_known and _sideways(tr, s)
    coming = tr.velocity_known and not tr.passer and tr.speed_mps >= s.release_speed_mps
    if not coming:
        tr.approaching = False
    elif not tr.approaching:
        tr.approaching = fall_of(tr) >= s.approach_fall_m


def _sideways(tr: Track, s: VisionSettings) -> bool:
    side = abs(tr.vx_mps)
    return side > s.passing_speed_mps and side > s.passer_ratio * abs(tr.speed_mps)


def fall_of(tr: Track) -> float:
    """How much nearer the track is now than at its farthest within the approach window."""
    if not tr.path:
        return 0.0
    return max(z for _, z in tr.path) - tr.path[-1][1]


def attend(tracks: list[Track], current: int | None, s: VisionSettings) -> Track | None:
    """The person to attend to: the closest confirmed one inside the attention region, kept
    until they leave it, unless someone else comes ``switch_margin_m`` closer — and is neither
    just walking past between the robot and its user nor too new to say."""
    if s.paper_mode:
        return _paper_attend(tracks, current, s)
    inside = [t for t in tracks if t.hits >= s.confirm_frames and in_cone(t, s)]
    kept = next((t for t in tracks if t.id == current), None)
    if kept is None or not in_cone(kept, s, 1.25):
        settled = [t for t in inside if not t.passer]
        return min(settled or inside, key=lambda t: t.z_m, default=None)
    challengers = [
        t
        for t in inside
        if t is not kept
        and t.velocity_known
        and not t.passer
        and abs(t.vx_mps) <= s.passing_speed_mps
        and t.z_m < kept.z_m - s.switch_margin_m
    ]
    return min(challengers, key=lambda t: t.z_m, default=kept)


def in_cone(t: Track, s: VisionSettings, widen: float = 1.0) -> bool:
    """Inside the attention cone (``widen`` times as wide: a kept user leaves it only beyond)."""
    half = max(
        s.attention_min_half_width_m, t.z_m * math.tan(math.radians(s.attention_half_angle_deg))
    )
    return abs(t.x_m) <= widen * half


def _paper_attend(tracks: list[Track], current: int | None, s: VisionSettings) -> Track | None:
    """v3.0: a band ``central_half_width_m`` either side of the axis, challengers from their
    second frame on."""
    central = [
        t for t in tracks if t.hits >= s.confirm_frames and abs(t.x_m) <= s.central_half_width_m
    ]
    kept = next((t for t in tracks if t.id == current), None)
    if kept is None or abs(kept.x_m) > 1.25 * s.central_half_width_m:
        return min(central, key=lambda t: t.z_m, default=None)
    challengers = [
        t
        for t in central
        if t is not kept
        and abs(t.vx_mps) <= s.passing_speed_mps
        and t.z_m < kept.z_m - s.switch_margin_m
    ]
    return min(challengers, key=lambda t: t.z_m, default=kept)
