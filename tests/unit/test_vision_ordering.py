"""Frame times in the vision core: old frames dropped, a bad time line healed, skew refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from common.messages import DepthFrame
from services.vision.core import FrameResult, Rejected, VisionCore
from services.vision.ordering import FrameOrder
from services.vision.settings import VisionSettings
from sim.camera.camera import CameraSim
from sim.camera.render import Intrinsics
from sim.camera.scenario import stand

pytestmark = pytest.mark.unit

SMALL = Intrinsics(320, 240, 200.0, 200.0, 160.0, 120.0)


def flat(t: float) -> DepthFrame:
    return DepthFrame(
        seq=1, t=t, depth_mm=np.zeros((240, 320), np.uint16), fx=200.0, fy=200.0, cx=160.0, cy=120.0
    )


def outcome(core: VisionCore, t: float, now: float | None = None) -> str:
    result = core.process(flat(t), now)
    return result.reason if isinstance(result, Rejected) else "used"


def test_one_frame_from_the_future_does_not_poison_the_core() -> None:
    """A frame stamped 1e11 once made every later real frame out of order, for good."""
    core = VisionCore(VisionSettings())
    assert [outcome(core, t) for t in (1.0, 1.1, 1e11)] == ["used"] * 3
    real = [outcome(core, 1.2 + i / 10) for i in range(8)]
    assert real == ["out_of_order"] * 4 + ["used"] * 4
    assert core.last_t == pytest.approx(1.9) and core.order.reanchors == 1


def test_single_old_frames_between_new_ones_never_take_over() -> None:
    core = VisionCore(VisionSettings())
    got = []
    for i in range(20):
        got.append(outcome(core, 100.0 + i))
        got.append(outcome(core, 50.0 + i))  # a stale publisher, in order, interleaved
    assert got == ["used", "out_of_order"] * 20
    assert core.order.reanchors == 0


def test_old_frames_out_of_order_among_themselves_are_not_a_time_line() -> None:
    core = VisionCore(VisionSettings())
    outcome(core, 1e11)
    got = [outcome(core, t) for t in (5.0, 4.0, 6.0, 3.0, 7.0, 2.0, 8.0, 1.0, 9.0, 0.5)]
    assert set(got) == {"out_of_order"}


def test_a_frame_far_from_the_wall_clock_is_refused_and_counted() -> None:
    core = VisionCore(VisionSettings())  # max_clock_skew_s = 30 by default
    now = 1_700_000_000.0
    assert outcome(core, 1e11, now) == "clock_skew"
    assert outcome(core, now - 40.0, now) == "clock_skew"  # a stale camera clock too
    assert outcome(core, now - 0.05, now) == "used"
    assert outcome(core, now + 0.05, now + 0.1) == "used"
    assert outcome(core, 1e11) == "used"  # no wall clock given (a recording): no check
    off = VisionCore(replace(VisionSettings(), max_clock_skew_s=0.0))
    assert outcome(off, 1e11, now) == "used"


def test_reanchoring_forgets_the_old_tracks_but_not_their_ids() -> None:
    sim = CameraSim(stand(1.70, 2.0), intrinsics=SMALL)
    core = VisionCore(VisionSettings())
    for i in range(4):
        result = core.process(sim.frame(i / 30))
    assert isinstance(result, FrameResult) and result.observation.present
    old_id = result.observation.track_id
    core.process(replace(sim.frame(5 / 30), t=1e11))
    results = [core.process(sim.frame((6 + i) / 30)) for i in range(8)]
    assert [isinstance(r, Rejected) for r in results[:4]] == [True] * 4
    last = results[-1]
    assert isinstance(last, FrameResult) and last.observation.present
    assert last.observation.track_id > old_id
    assert last.observation.speed_mps == pytest.approx(0.0, abs=0.1)


def test_a_content_refusal_in_the_run_still_reanchors_on_the_next_frame() -> None:
    order = FrameOrder(reanchor_frames=3)
    order.use(1e11, order.check(1e11))
    assert [order.check(t) for t in (1.0, 2.0, 3.0)] == ["out_of_order"] * 2 + ["reanchor"]
    assert order.check(4.0) == "reanchor"  # the frame at 3.0 was refused for its content
    order.use(4.0, "reanchor")
    assert order.newest == 4.0 and order.check(4.5) == "newer" and order.reanchors == 1
