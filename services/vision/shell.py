"""``huggiebot vision``: depth frames → UserObservations on vision/user, previews on
vision/preview.

The camera (or the bus) leaves each frame in a one-frame mailbox; one processing thread takes
the newest, runs the core and publishes, so vision never falls behind the camera: frames that
arrive while one is being processed replace each other and are counted as skipped. A frame the
core refuses (too small, wrong size, nonsense intrinsics, stamped too far from this machine's
clock, out of order, garbage) is dropped and counted by reason; undecodable ones are dropped
and counted by the runtime. Neither stops the service. The clock check is off for a recording
(``source = "bag"``), whose frames carry the times they were recorded at.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections import Counter, deque
from pathlib import Path

import cv2

from common.config import Source
from common.fields import Scalar
from common.messages import DepthFrame, PreviewImage, UserObservation
from common.runtime import Service, ServiceSpec
from services.vision import preview
from services.vision.core import FrameResult, Rejected, VisionCore
from services.vision.latest import LatestFrame
from services.vision.settings import OPTIONS, VisionSettings
from services.vision.sources import BusSource, DepthSource, RealSenseSource

log = logging.getLogger("huggiebot.vision")

TAKE_TIMEOUT_S = 0.1
DRAIN_TIMEOUT_S = 5.0
SPEC = ServiceSpec("vision", VisionSettings, OPTIONS)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Find the person in front of the robot in depth frames and publish, for every frame, a "
        "UserObservation on huggiebot/<robot>/vision/user (present, distance, height by the "
        "paper's Eq. 1 averaged over 5 frames, speed, approaching, in personal space), and a "
        "small annotated JPEG on vision/preview. Sources: 'bus' (camera/depth, from the "
        "simulator or a replay), 'realsense' (a live camera), 'bag FILE' (a RealSense "
        "recording, .db3 or .bag)."
    )
    SPEC.add_options(parser)


class VisionShell:
    """Wires a source, the core and the bus together."""

    def __init__(self, service: Service, settings: VisionSettings, source: DepthSource) -> None:
        self.service = service
        self.settings = settings
        self.source = source
        self.core = VisionCore(settings)
        lossless = settings.source == "bag" and not settings.real_time
        self.mailbox: LatestFrame[DepthFrame] = LatestFrame(lossless=lossless)
        self.users = service.publisher(service.keys.vision_user, UserObservation)
        self.previews = service.publisher(service.keys.vision_preview, PreviewImage)
        self.rejected: Counter[str] = Counter()
        self.errors = 0
        self.failed = False
        self.processed = 0
        self.delays: deque[float] = deque(maxlen=2000)
        self.process_s: deque[float] = deque(maxlen=2000)
        self.last_preview_t: float | None = None
        self.check_skew = settings.source != "bag" and settings.max_clock_skew_s > 0
        self.reanchors = 0
        self._stop: threading.Event | None = None
        source.start(self.on_frame)
        service.thread(self.feed, name="camera")
        service.thread(self.work, name="vision")
        service.status_detail = self.detail

    def on_frame(self, frame: DepthFrame) -> None:
        self.mailbox.put(frame, self._stop)

    def feed(self, stop: threading.Event) -> None:
        """The source's loop; when a recording ends, finish its frames and stop the service."""
        self._stop = stop
        log.info("reading %s", self.source.description)
        try:
            self.source.run(stop)
        except Exception as exc:
            log.error("%s failed: %s", self.source.description, exc)
            self.failed = True
            self.service.stop()
            return
        if not stop.is_set():
            self.mailbox.drain(DRAIN_TIMEOUT_S)
            log.info("source ended; stopping")
            self.service.stop()

    def work(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.service.failpoint("vision")
            item = self.mailbox.take(TAKE_TIMEOUT_S)
            if item is None:
                continue
            try:
                self.handle(*item)
            except Exception:
                self.errors += 1
                if self.errors in (1, 10, 100) or self.errors % 1000 == 0:
                    log.exception("frame failed (%d so far)", self.errors)
            finally:
                self.mailbox.done()

    def handle(self, frame: DepthFrame, arrival: float) -> None:
        started = time.monotonic()
        result = self.core.process(frame, time.time() if self.check_skew else None)
        if self.core.order.reanchors != self.reanchors:
            self.reanchors = self.core.order.reanchors
            log.warning(
                "frame times went back for %d frames in a row: following the new time line "
                "from t=%.3f (%d so far)",
                self.settings.reanchor_frames,
                frame.t,
                self.reanchors,
            )
        if isinstance(result, Rejected):
            self.rejected[result.reason] += 1
            n = self.rejected[result.reason]
            if n in (1, 10, 100, 1000) or n % 10000 == 0:
                log.warning("dropped a frame (%s, %d so far): %s", result.reason, n, result.detail)
            return
        self.users.put(result.observation.message(self.users.next_seq()))
        done = time.monotonic()
        self.delays.append(done - arrival)
        self.process_s.append(done - started)
        self.processed += 1
        self._maybe_preview(frame, result)

    def _maybe_preview(self, frame: DepthFrame, result: FrameResult) -> None:
        hz = self.settings.preview_hz
        last = self.last_preview_t
        if hz <= 0 or (last is not None and last <= frame.t < last + 1.0 / hz):
            return  # at most hz a second on message time (a time line gone back starts again)
        self.last_preview_t = frame.t
        img = preview.draw(frame, result, self.settings.preview_width, self.settings.max_depth_m)
        self.previews.put(
            preview.encode(img, self.previews.next_seq(), frame.t, self.settings.preview_quality)
        )

    def detail(self) -> dict[str, Scalar]:
        """Frames processed, skipped and dropped; frame-in → published delay p50/p99."""
        out: dict[str, Scalar] = {
            "source": self.settings.source,
            "processed": self.processed,
            "skipped": self.mailbox.skipped,
            "errors": self.errors,
            "reanchors": self.reanchors,
            **{f"rejected_{k}": v for k, v in sorted(self.rejected.items())},
            **self.source.stats(),
        }
        for name, values in (("frame_to_publish", self.delays), ("process", self.process_s)):
            ordered = sorted(values)
            if ordered:
                out[f"{name}_p50_ms"] = round(ordered[len(ordered) // 2] * 1e3, 3)
                out[f"{name}_p99_ms"] = round(ordered[int(len(ordered) * 0.99)] * 1e3, 3)
        return out


def make_source(service: Service, s: VisionSettings) -> DepthSource:
    if s.source == "bus":
        return BusSource(service, service.keys.camera_depth)
    return RealSenseSource(
        bag_file=Path(s.bag_file) if s.source == "bag" else None,
        serial=s.serial,
        width=s.width,
        height=s.height,
        fps=s.fps,
        real_time=s.real_time,
        loop=s.loop,
    )


def run(args: argparse.Namespace, source: Source) -> int:
    service, vision = SPEC.start(args, source)
    if vision.source == "bag" and not Path(vision.bag_file).is_file():
        log.error("'bag' needs an existing recording file, got %r", vision.bag_file)
        return 2
    cv2.setNumThreads(vision.threads)
    shell = VisionShell(service, vision, make_source(service, vision))
    code = service.run()
    return 1 if shell.failed else code
