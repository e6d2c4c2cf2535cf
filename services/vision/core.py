"""The vision core: a depth frame in, what the robot should know about its user out.

Pure: no bus, no camera, no clock — time is the frame's ``t``. One call per frame::

    core = VisionCore(VisionSettings())
    result = core.process(frame)          # FrameResult, or a Rejected frame
    msg = result.observation.message(seq)

(``process(frame, now=time.time())`` also refuses frames stamped further than
``max_clock_skew_s`` from that wall clock; see ordering.py for how frame times are judged.)

Steps: check the frame, segment people (segment.py), estimate each one's height by Eq. 1
(height.py), then ``step``: track them and their speed (tracking.py), choose whom to attend to,
and report that one person: present, distance, 5-sample mean height, speed, approaching, in
personal space. ``step`` alone is the second half for detections that come from elsewhere: the
simulator's stand-in for vision (``huggiebot sim --no-camera``) gives it ideal detections of the
people it knows, so behavior gets what this tracker and attention make of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.messages import DepthFrame, UserObservation
from services.vision.height import height_of
from services.vision.occlusion import sights
from services.vision.ordering import FrameOrder, Verdict
from services.vision.segment import Detection, Intrinsics, Segmenter
from services.vision.settings import VisionSettings
from services.vision.tracking import Track, Tracker, attend

MIN_WIDTH, MIN_HEIGHT = 32, 24


@dataclass(frozen=True)
class Observation:
    """A UserObservation without its sequence number."""

    t: float
    present: bool
    track_id: int = -1
    distance_m: float | None = None
    height_m: float | None = None
    speed_mps: float = 0.0
    approaching: bool = False
    in_personal_space: bool = False
    bbox: tuple[int, int, int, int] = (0, 0, 0, 0)

    def message(self, seq: int) -> UserObservation:
        return UserObservation(
            seq=seq,
            t=self.t,
            present=self.present,
            track_id=self.track_id,
            distance_m=None if self.distance_m is None else min(self.distance_m, 20.0),
            height_m=None if self.height_m is None else min(max(self.height_m, 0.0), 3.0),
            speed_mps=max(-20.0, min(20.0, self.speed_mps)),
            approaching=self.approaching,
            in_personal_space=self.in_personal_space,
            bbox=self.bbox,
        )


@dataclass(frozen=True)
class TrackView:
    """What a viewer or a test may want to see of every track, attended or not."""

    id: int
    bbox: tuple[int, int, int, int]
    distance_m: float
    x_m: float
    height_m: float | None
    speed_mps: float
    approaching: bool
    seen_now: bool


@dataclass(frozen=True)
class Stepped:
    """What tracking and attention made of one moment's detections."""

    observation: Observation
    tracks: tuple[TrackView, ...]


@dataclass(frozen=True)
class FrameResult:
    observation: Observation
    detections: tuple[Detection, ...]
    heights: tuple[float | None, ...]  # single Eq. 1 estimates, one per detection
    tracks: tuple[TrackView, ...]
    valid_share: float


@dataclass(frozen=True)
class Rejected:
    """A frame the core refused; ``reason`` is a short counter name."""

    reason: str
    detail: str


def intrinsics_of(frame: DepthFrame) -> Intrinsics:
    h, w = frame.depth_mm.shape
    return Intrinsics(w, h, frame.fx, frame.fy, frame.cx, frame.cy)


class VisionCore:
    def __init__(self, settings: VisionSettings) -> None:
        self.s = settings
        self.segmenter = Segmenter(settings)
        self.tracker = Tracker(settings)
        self.attended: int | None = None
        self.order = FrameOrder(settings.reanchor_frames, settings.max_clock_skew_s)

    @property
    def last_t(self) -> float | None:
        """The newest frame time used."""
        return self.order.newest

    def check(self, frame: DepthFrame, now: float | None = None) -> Rejected | Verdict:
        """Why this frame cannot be used, or how its time relates to the frames before it
        (``now``: the receiver's wall clock, for the skew check; None skips it)."""
        s = self.s
        h, w = frame.depth_mm.shape
        if w < MIN_WIDTH or h < MIN_HEIGHT:
            return Rejected("too_small", f"{w}x{h} is smaller than {MIN_WIDTH}x{MIN_HEIGHT}")
        if (s.expect_width and w != s.expect_width) or (s.expect_height and h != s.expect_height):
            return Rejected("wrong_size", f"{w}x{h}, expected {s.expect_width}x{s.expect_height}")
        if not (0 <= frame.cx <= w and 0 <= frame.cy <= h) or not 0.5 <= frame.fx / frame.fy <= 2:
            return Rejected("bad_intrinsics", f"c=({frame.cx}, {frame.cy}) for {w}x{h}")
        verdict = self.order.check(frame.t, now)
        if verdict == "clock_skew":
            return Rejected("clock_skew", f"t={frame.t} is {frame.t - (now or 0.0):+.1f} s off")
        if verdict == "out_of_order":
            return Rejected("out_of_order", f"t={frame.t} is not after {self.last_t}")
        return verdict

    def process(self, frame: DepthFrame, now: float | None = None) -> FrameResult | Rejected:
        verdict = self.check(frame, now)
        if isinstance(verdict, Rejected):
            return verdict
        k = intrinsics_of(frame)
        seg = self.segmenter.segment(frame.depth_mm, k)
        if seg.garbage:
            return Rejected("garbage", f"{seg.jump_share:.0%} of neighbouring depths jump")
        if verdict == "reanchor":  # a new time line: the tracks' times belong to the old one
            self.tracker.clear()
            self.attended = None
        self.order.use(frame.t, verdict)
        s = self.s
        heights = tuple(
            height_of(d, k, s.camera_height_m, s.alpha, s.head_depth_offset_m)
            for d in seg.detections
        )
        stepped = self.step(frame.t, seg.detections, heights, k.width)
        return FrameResult(
            observation=stepped.observation,
            detections=seg.detections,
            heights=heights,
            tracks=stepped.tracks,
            valid_share=seg.valid_share,
        )

    def step(
        self,
        t: float,
        detections: tuple[Detection, ...],
        heights: tuple[float | None, ...],
        image_width: int,
    ) -> Stepped:
        """One moment's detections (each with its single Eq. 1 height, None when the crown is
        not in view) through the tracker and attention; ``image_width`` in pixels, for which
        detections the image's side edge cuts. Times must increase: ``process`` checks frames,
        any other caller its own source."""
        seen = sights(detections, image_width, 2 * self.s.downsample)
        self.tracker.update(t, detections, list(heights), seen)
        chosen = attend(self.tracker.tracks, self.attended, self.s)
        self.attended = chosen.id if chosen is not None else None
        return Stepped(_observe(t, chosen), tuple(_view(tr) for tr in self.tracker.tracks))


def _observe(t: float, tr: Track | None) -> Observation:
    if tr is None:
        return Observation(t=t, present=False)
    return Observation(
        t=t,
        present=True,
        track_id=tr.id,
        distance_m=tr.z_m,
        height_m=tr.heights.value,
        speed_mps=tr.speed_mps,
        approaching=tr.approaching,
        in_personal_space=tr.in_personal_space,
        bbox=tr.detection.bbox,
    )


def _view(tr: Track) -> TrackView:
    return TrackView(
        id=tr.id,
        bbox=tr.detection.bbox,
        distance_m=tr.z_m,
        x_m=tr.x_m,
        height_m=tr.heights.value,
        speed_mps=tr.speed_mps,
        approaching=tr.approaching,
        seen_now=tr.seen_now,
    )
