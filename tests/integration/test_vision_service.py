"""A real `huggiebot vision` process fed simulated depth frames over a real bus."""

from __future__ import annotations

import itertools
import time
from types import TracebackType

import cv2
import numpy as np
import pytest

from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import DepthFrame, PreviewImage, ServiceStatus, UserObservation
from common.runtime import wait_for_services
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import walk_in
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_ready import send_until
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
FPS = 15.0
WALK_STARTS_S = 1.0


class Camera:
    """The test's end of camera/depth: scenario frames stamped with a clock it advances, from
    the wall clock at start (vision refuses frames more than 30 s off its own clock)."""

    def __init__(self, port: int, sim: CameraSim) -> None:
        self.sim = sim
        self.session = open_session(BusSettings(port=port))
        self.pub = self.session.declare_publisher(KEYS.camera_depth)
        self.t = time.time()
        self.seq = 0
        self.standing = sim.depth_m(0.0)

    def send(self, scenario_t: float | None = None) -> float:
        """One frame of the scenario at ``scenario_t`` (None: the person standing), 1/FPS
        after the previous one; returns its message time."""
        self.t += 1 / FPS
        self.seq += 1
        clean = self.standing if scenario_t is None else None
        f = self.sim.frame(scenario_t or 0.0, seq=self.seq, clean=clean)
        self.put(DepthFrame(seq=f.seq, t=self.t, depth_mm=f.depth_mm, fx=f.fx, fy=f.fy,
                            cx=f.cx, cy=f.cy).encode())  # fmt: skip
        return self.t

    def put(self, payload: bytes) -> None:
        self.pub.put(payload)

    def bad(self, depth: np.ndarray, cx: float = 640.0, cy: float = 360.0) -> None:
        self.t += 1 / FPS
        self.put(DepthFrame(seq=1, t=self.t, depth_mm=depth.astype(np.uint16), fx=651.55,
                            fy=651.55, cx=cx, cy=cy).encode())  # fmt: skip

    def close(self) -> None:
        self.pub.undeclare()
        self.session.close()

    def __enter__(self) -> Camera:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def answered(users: Probe[UserObservation], t: float) -> bool:
    return any(o.t == t for o in users.snapshot())


def rejected(status: Probe[ServiceStatus], reason: str) -> int:
    got = status.snapshot()
    value = got[-1].detail.get(f"rejected_{reason}", 0) if got else 0
    return int(value) if isinstance(value, int) else 0


def test_vision_follows_a_walk_in_and_survives_bad_frames(procs: Procs, bus_port: int) -> None:
    sim = CameraSim(walk_in(1.70, wait_s=WALK_STARTS_S), rate_hz=FPS, noise=NoiseModel(), seed=8)
    with (
        Probe(bus_port, KEYS.vision_user, UserObservation) as users,
        Probe(bus_port, KEYS.vision_preview, PreviewImage) as previews,
        Probe(bus_port, KEYS.status("vision"), ServiceStatus) as status,
        Camera(bus_port, sim) as cam,
    ):
        # the runtime's own clock window off, so the frame from the future below reaches
        # the vision core, whose clock check (max_clock_skew_s) is the one tested here
        no_window = {"HUGGIEBOT_RUNTIME_MAX_SKEW_S": "0"}
        vision = procs.huggiebot("vision", name="vision", env=no_window)
        vision.wait_for_output("reading bus", timeout=20)
        assert not wait_for_services(cam.session, KEYS, ["vision"], timeout_s=10)
        # frames of the person standing until vision's answers reach us
        send_until(lambda _: cam.send(), users.snapshot, timeout=10, every=1 / FPS)

        base = cam.t + 1 / FPS
        started = time.monotonic()
        for i in range(int(2.0 * FPS)):
            last = cam.send(i / FPS)
            # the camera's pace, frame by frame: not a synchronisation
            time.sleep(max(0.0, started + (i + 1) / FPS - time.monotonic()))
        wait_until(lambda: answered(users, last), timeout=5)
        walk = [o for o in users.snapshot() if o.t >= base]
        fired = next((o.t - base for o in walk if o.approaching), None)
        assert fired is not None and WALK_STARTS_S < fired <= WALK_STARTS_S + 0.5
        assert all(o.present for o in walk) and len({o.track_id for o in walk}) == 1
        heights = [o.height_m for o in walk if o.height_m is not None and o.t < base + 1.0]
        assert heights and abs(float(np.mean(heights)) - 1.70) < 0.04
        seqs = [o.seq for o in users.snapshot()]
        assert seqs == sorted(set(seqs))

        # Bad frames: undecodable bytes, a tiny frame, random noise: counted, never fatal.
        # One at a time: vision keeps only the newest frame while it works on one, so a frame
        # sent right behind another may replace it unseen (counted as skipped, not rejected).
        cam.put(b"\x93\xa5hello, not a frame")
        cam.bad(np.zeros((2, 2)), cx=1.0, cy=1.0)
        wait_until(
            lambda: (
                rejected(status, "too_small") >= 1 and status.snapshot()[-1].dropped_invalid >= 1
            ),
            timeout=5,
        )
        cam.bad(np.random.default_rng(0).integers(0, 65535, (720, 1280)))
        wait_until(lambda: rejected(status, "garbage") >= 1, timeout=5)

        # One frame from the far future is refused, and does not stop the frames after it.
        future = cam.t
        cam.t = 9e10  # what one bad clock once stamped
        cam.send()
        cam.t = future
        after = [cam.send() for _ in range(3)]
        wait_until(lambda: answered(users, after[-1]), timeout=5)
        wait_until(lambda: rejected(status, "clock_skew") == 1, timeout=3)
        assert not any(o.t > 1e10 for o in users.snapshot())

        # A burst faster than real time: the newest frame is still the one answered.
        for _ in range(30):
            burst_end = cam.send()
        wait_until(lambda: answered(users, burst_end), timeout=5)

        shown = previews.snapshot()
        assert shown and shown[-1].encoding == "jpeg"
        gaps = [b.t - a.t for a, b in itertools.pairwise(shown)]
        assert all(g >= 0.5 - 1e-6 for g in gaps), gaps  # at most 2 a second
        img = cv2.imdecode(shown[-1].data, cv2.IMREAD_COLOR)
        assert img is not None and img.shape[1] == 320
        wait_until(lambda: "frame_to_publish_p99_ms" in status.snapshot()[-1].detail, timeout=3)
        assert users.invalid == 0 and previews.invalid == 0
        assert vision.popen.poll() is None
        assert "Traceback" not in vision.stderr()
