"""A real RealSense recording, written by pyrealsense2's software device and recorder from
simulated frames, played back through the SDK's pipeline with no camera attached."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from common.messages import DepthFrame, ServiceStatus, UserObservation
from services.vision.core import FrameResult, VisionCore
from services.vision.settings import VisionSettings
from services.vision.sources import RealSenseSource
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import walk_in
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
# pyrealsense2 is installed; what it lacks without the Debian package is libusb, an ImportError
# that is not ModuleNotFoundError, which importorskip lets through unless told
pytest.importorskip(
    "pyrealsense2",
    reason="pyrealsense2 needs the Debian package libusb-1.0-0",
    exc_type=ImportError,
)

FPS = 15
WALK_STARTS_S = 0.6
END_S = 1.6


def recorded_frames() -> list[DepthFrame]:
    scenario = walk_in(1.75, start_z=2.4, wait_s=WALK_STARTS_S, speed_mps=1.0)
    sim = CameraSim(scenario, rate_hz=FPS, noise=NoiseModel(), seed=11, start_time=0.0)
    return [f for f in sim.frames() if f.t <= END_S]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, list[DepthFrame]]]:
    from sim.camera.recording import record

    frames = recorded_frames()
    path = tmp_path_factory.mktemp("bag") / "walk_in.db3"
    assert record(frames, path, fps=FPS) == len(frames)
    yield path, frames
    path.unlink(missing_ok=True)


def test_the_recorder_refuses_what_librealsense_cannot_write(tmp_path: Path) -> None:
    from sim.camera.recording import record

    with pytest.raises(ValueError, match="db3"):
        record([CameraSim(walk_in()).frame(0.0)], tmp_path / "x.bag")


def test_playback_returns_every_frame_with_its_intrinsics(
    recording: tuple[Path, list[DepthFrame]],
) -> None:
    path, sent = recording
    got: list[DepthFrame] = []
    source = RealSenseSource(bag_file=path, real_time=False, clock=lambda: 1_700_000_000.0)
    source.start(got.append)
    source.run(threading.Event())
    assert source.ended and source.skipped == 0
    assert len(got) == len(sent)
    for a, b in zip(got, sent, strict=True):
        assert np.array_equal(a.depth_mm, b.depth_mm)
        assert (a.fx, a.fy, a.cx, a.cy) == pytest.approx((b.fx, b.fy, b.cx, b.cy))
    steps = np.diff([f.t for f in got])
    assert steps == pytest.approx(np.full(len(steps), 1 / FPS), abs=1e-3)
    assert got[0].t == pytest.approx(1_700_000_000.0)

    core = VisionCore(VisionSettings())
    obs = [r.observation for f in got if isinstance(r := core.process(f), FrameResult)]
    assert len(obs) == len(got)
    fired = next((o.t - got[0].t for o in obs if o.approaching), None)
    assert fired is not None and WALK_STARTS_S < fired <= WALK_STARTS_S + 0.5
    heights = [o.height_m for o in obs if o.height_m is not None]
    assert heights and abs(heights[0] - 1.75) < 0.04


def test_huggiebot_vision_plays_a_recording_and_stops_at_its_end(
    procs: Procs, bus_port: int, recording: tuple[Path, list[DepthFrame]]
) -> None:
    path, sent = recording
    with Probe(bus_port, "huggiebot/huggie/vision/user", UserObservation) as users:
        vision = procs.huggiebot(
            "vision", "bag", str(path), "--no-real-time", "--preview-hz", "0", name="vision"
        )
        assert vision.wait(timeout=30) == 0, vision.stderr()[-3000:]
        # The first few may go out before the subscription reaches the new process.
        wait_until(lambda: len(users.snapshot()) >= len(sent) // 2, timeout=5)
    got = users.snapshot()
    assert any(o.approaching for o in got) and len(got) <= len(sent)
    assert "ended after" in vision.stderr() and "Traceback" not in vision.stderr()


def test_no_camera_is_retried_and_a_broken_recording_is_an_error(
    procs: Procs, bus_port: int, tmp_path: Path
) -> None:
    with Probe(bus_port, "huggiebot/huggie/status/vision", ServiceStatus) as status:
        live = procs.huggiebot("vision", "realsense", name="live")
        live.wait_for_output("no RealSense camera", timeout=20)
        wait_until(status.snapshot, timeout=5)
        assert status.snapshot()[-1].detail["camera_connected"] is False
        live.signal(signal.SIGTERM)
        assert live.wait(timeout=10) == 0
    junk = tmp_path / "junk.db3"
    junk.write_bytes(b"not a recording")
    broken = procs.huggiebot("vision", "bag", str(junk), name="broken")
    assert broken.wait(timeout=20) == 1
    assert "cannot play" in broken.stderr() and "Traceback" not in broken.stderr()
    missing = procs.huggiebot("vision", "bag", str(tmp_path / "none.db3"), name="missing")
    assert missing.wait(timeout=20) == 2
