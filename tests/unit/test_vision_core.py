"""The vision core's edges: bad frames, empty scenes, the background model, the preview and
the one-frame mailbox."""

from __future__ import annotations

import threading
from dataclasses import replace

import cv2
import numpy as np
import pytest

from common.messages import DepthFrame, PreviewImage
from services.vision import preview
from services.vision.core import FrameResult, Rejected, VisionCore
from services.vision.latest import LatestFrame
from services.vision.settings import VisionSettings
from sim.camera.body import Body
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Path, Person, Scenario, stand

pytestmark = pytest.mark.unit


def frame(depth: np.ndarray, t: float = 1.0, **intrinsics: float) -> DepthFrame:
    k = {"fx": 651.55, "fy": 651.55, "cx": depth.shape[1] / 2, "cy": depth.shape[0] / 2}
    return DepthFrame(seq=1, t=t, depth_mm=depth.astype(np.uint16), **(k | intrinsics))


def rejected(core: VisionCore, f: DepthFrame) -> str:
    result = core.process(f)
    assert isinstance(result, Rejected), result
    return result.reason


def test_bad_frames_are_refused_with_a_reason() -> None:
    rng = np.random.default_rng(0)
    core = VisionCore(replace(VisionSettings(), expect_width=1280, expect_height=720))
    assert rejected(core, frame(np.zeros((2, 2)))) == "too_small"
    assert rejected(core, frame(np.zeros((480, 640)))) == "wrong_size"
    assert rejected(core, frame(np.zeros((720, 1280)), cx=5000.0)) == "bad_intrinsics"
    noise = rng.integers(300, 4500, (720, 1280))
    assert rejected(core, frame(noise)) == "garbage"
    assert rejected(core, frame(rng.integers(0, 65535, (720, 1280)))) == "garbage"
    assert isinstance(core.process(frame(np.zeros((720, 1280)), t=2.0)), FrameResult)
    assert rejected(core, frame(np.zeros((720, 1280)), t=2.0)) == "out_of_order"


@pytest.mark.parametrize("value", [0, 1, 65535])
def test_flat_frames_show_nobody(value: int) -> None:
    result = VisionCore(VisionSettings()).process(frame(np.full((720, 1280), value)))
    assert isinstance(result, FrameResult)
    assert not result.observation.present
    assert result.observation.message(1).track_id == -1


def test_any_frame_size_with_its_own_intrinsics_works() -> None:
    """A 848 x 480 stream (the D435's other common mode) is measured just as well."""
    from sim.camera.render import Intrinsics

    k = Intrinsics(848, 480, 425.0, 425.0, 424.0, 240.0)
    sim = CameraSim(stand(1.60, 2.0), intrinsics=k)
    core = VisionCore(VisionSettings())
    for i in range(5):
        result = core.process(sim.frame(i / 30))
    assert isinstance(result, FrameResult)
    assert result.observation.height_m == pytest.approx(1.60, abs=0.02)


def mannequin_and_walker() -> Scenario:
    mannequin = Person(Body(1.75), Path(((0.0, 0.3, 2.0),)), yaw=0.0)
    walker = Person(Body(1.60), Path(((0.0, -3.0, 1.4), (0.5, -3.0, 1.4), (2.5, 0.0, 1.4))))
    return Scenario("mannequin", (mannequin, walker), 3.0)


def test_the_background_model_ignores_what_was_there_from_the_start() -> None:
    sim = CameraSim(mannequin_and_walker(), rate_hz=15, noise=NoiseModel(), seed=9)
    plain = VisionCore(VisionSettings())
    learning = VisionCore(replace(VisionSettings(), background=True))
    first_plain, first_learning = [], []
    for t in sim.times():
        f = sim.frame(t)
        a, b = plain.process(f), learning.process(f)
        assert isinstance(a, FrameResult) and isinstance(b, FrameResult)
        first_plain.append(a.observation)
        first_learning.append(b.observation)
    assert first_plain[3].present and first_plain[3].distance_m == pytest.approx(2.0, abs=0.15)
    assert not any(o.present for o in first_learning[:5])
    late = [o for o in first_learning if o.t > 2.6]
    assert late and all(o.present and abs((o.distance_m or 0) - 1.4) < 0.15 for o in late)


def test_the_preview_is_a_small_jpeg_with_the_people_boxed() -> None:
    sim = CameraSim(stand(1.70, 2.0))
    core = VisionCore(VisionSettings())
    f = sim.frame(0.0)
    core.process(f)
    f2 = sim.frame(0.1)
    result = core.process(f2)
    assert isinstance(result, FrameResult)
    img = preview.draw(f2, result, 320, 4.5)
    assert img.shape == (180, 320, 3)
    msg = preview.encode(img, seq=1, t=f2.t, quality=70)
    back = PreviewImage.decode(msg.encode())
    assert back.width == 320 and back.height == 180 and back.encoding == "jpeg"
    assert len(back.data) < 40_000
    decoded = cv2.imdecode(back.data, cv2.IMREAD_COLOR)
    assert decoded is not None and decoded.shape == (180, 320, 3)


def test_the_mailbox_keeps_the_newest_and_counts_the_rest() -> None:
    box: LatestFrame[int] = LatestFrame()
    for i in range(5):
        box.put(i)
    item = box.take(0.1)
    assert item is not None and item[0] == 4
    assert box.skipped == 4
    assert box.take(0.01) is None


def test_a_lossless_mailbox_makes_the_producer_wait() -> None:
    box: LatestFrame[int] = LatestFrame(lossless=True)
    stop = threading.Event()

    def produce() -> None:
        for i in range(20):
            box.put(i, stop)

    producer = threading.Thread(target=produce)
    producer.start()
    got: list[int] = []
    while len(got) < 20:
        item = box.take(1.0)
        assert item is not None
        got.append(item[0])
        box.done()
    producer.join(timeout=2)
    assert got == list(range(20)) and box.skipped == 0
    assert box.drain(0.5)
