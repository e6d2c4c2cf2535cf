"""The stand-in for vision in ``huggiebot sim --no-camera``: UserObservations from the truth.

The launcher starts it as its ``vision`` child (``python -m sim.camera.stand_in``), in place
of ``huggiebot vision``. It runs under vision's name and identity: it holds vision's liveliness
token, publishes vision's status and puts on vision/user only, so behavior waits for it and
notices its loss exactly as it does vision's, and on the secure bus it has no right vision
lacks (vision may read sim/truth, which only a simulator publishes). The world puts where its
people stand on sim/truth (label ``people``) at the camera's rate; each such moment becomes the
detections a noiseless image would give (``sim/camera/ideal.py``) and goes through vision's own
``VisionCore.step``: the same tracker (speed, approach, personal space, the 5-sample height
mean) and the same attention, with the ``[vision]`` settings (``paper_mode`` included). What
is lost: Eq. 1's measurement and the segmentation of real images (their noise, misses and
merges), and the 16 MB/s of depth frames that cost the machine most of a core.

As in vision's shell, with its one-item mailbox, one worker thread takes the newest moment,
steps the core and publishes, calling the same failpoint (``vision``), so the fault suite's
signals fail it the same way.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading

from common.config import Source
from common.fields import Scalar
from common.messages import SimTruth, UserObservation
from common.runtime import Service, ServiceSpec
from services.vision.core import VisionCore
from services.vision.latest import LatestFrame
from services.vision.segment import Intrinsics
from services.vision.settings import VisionSettings
from sim.camera import ideal
from sim.camera.render import REALSENSE

log = logging.getLogger("huggiebot.vision")

LABEL = "people"
"""The sim/truth label of the world's people, for the stand-in."""
TAKE_TIMEOUT_S = 0.1
SPEC = ServiceSpec("vision", VisionSettings)
CAMERA = Intrinsics(
    REALSENSE.width, REALSENSE.height, REALSENSE.fx, REALSENSE.fy, REALSENSE.cx, REALSENSE.cy
)
"""The simulated RealSense that is not rendered: the image the ideal detections lie in."""


class StandIn:
    """The world's people in, vision's UserObservations out."""

    def __init__(self, service: Service, settings: VisionSettings) -> None:
        self.service = service
        self.settings = settings
        self.core = VisionCore(settings)
        self.users = service.publisher(service.keys.vision_user, UserObservation)
        self.processed = 0
        self.stale = 0
        self.mailbox: LatestFrame[SimTruth] = LatestFrame()
        self._last_t: float | None = None
        service.subscribe(service.keys.sim_truth, SimTruth, self.on_truth)
        service.thread(self.work, name="vision")
        service.status_detail = self.detail

    def on_truth(self, msg: SimTruth, _key: str) -> None:
        if msg.label != LABEL:
            return
        self.mailbox.put(msg)

    def work(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.service.failpoint("vision")
            item = self.mailbox.take(TAKE_TIMEOUT_S)
            if item is None:
                continue
            try:
                self.handle(item[0])
            finally:
                self.mailbox.done()

    def handle(self, msg: SimTruth) -> None:
        if self._last_t is not None and msg.t <= self._last_t:
            self.stale += 1  # the tracker's times must increase, as vision's frame order keeps
            return
        self._last_t = msg.t
        s = self.settings
        found, heights = ideal.detections(
            ideal.from_fields(msg.fields),
            CAMERA,
            s.camera_height_m,
            (s.min_depth_m, s.max_depth_m),
        )
        stepped = self.core.step(msg.t, found, heights, CAMERA.width)
        self.users.put(stepped.observation.message(self.users.next_seq()))
        self.processed += 1

    def detail(self) -> dict[str, Scalar]:
        return {"source": "stand-in", "processed": self.processed, "stale": self.stale}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sim.camera.stand_in",
        description="vision's stand-in for 'huggiebot sim --no-camera': the world's people "
        "(sim/truth, label people) through vision's tracker and attention, on vision/user; "
        "configured by the environment, as the launcher's children are",
    )
    args = parser.parse_args(argv)
    service, settings = SPEC.start(args, Source())
    StandIn(service, settings)
    log.info("vision's stand-in: the world's people, no depth frames (huggiebot sim --no-camera)")
    return service.run()


if __name__ == "__main__":
    sys.exit(main())
