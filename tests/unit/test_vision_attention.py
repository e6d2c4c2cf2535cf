"""Whom vision attends to beyond the paper: a cone instead of a 1 m band, passers-by who can
neither take attention nor approach, and a user whose height survives someone crossing in
front (issue 11). Each case also runs in ``paper_mode``, where v3.0's failure comes back."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from services.vision.occlusion import Sight, sights
from services.vision.segment import Detection
from services.vision.settings import VisionSettings
from services.vision.tracking import Tracker, attend
from sim.camera.body import Body
from sim.camera.noise import NoiseModel
from sim.camera.render import REALSENSE
from sim.camera.scenario import Path, Person, Scenario, stand
from tests.helpers.vision_runs import Step, first_approach, run_scenario

pytestmark = pytest.mark.unit

PAPER = replace(VisionSettings(), paper_mode=True)
USER_Z = 2.5
USER_H, PASSER_H = 1.65, 1.85


def off_axis(angle_deg: float, range_m: float) -> Scenario:
    a = math.radians(angle_deg)
    return stand(1.70, z=range_m * math.cos(a), x=range_m * math.sin(a), duration_s=1.0)


def test_the_simulated_image_is_wider_than_30_degrees_either_side() -> None:
    half_fov = math.degrees(math.atan(REALSENSE.cx / REALSENSE.fx))
    assert 44 < half_fov < 45


def test_a_user_30_degrees_off_axis_at_2_5_m_is_attended() -> None:
    steps = run_scenario(off_axis(30, 2.5), 15, NoiseModel(), seed=3)
    assert all(s.result.detections for s in steps)  # in the image
    assert all(s.obs.present for s in steps[2:])
    assert all(
        abs((s.obs.distance_m or 0) - 2.5 * math.cos(math.radians(30))) < 0.15 for s in steps[2:]
    )


def test_paper_mode_never_attends_to_them() -> None:
    steps = run_scenario(off_axis(30, 2.5), 15, NoiseModel(), seed=3, settings=PAPER)
    assert all(s.result.detections for s in steps)
    assert not any(s.obs.present for s in steps)


def test_the_cone_keeps_someone_far_to_the_side_out() -> None:
    steps = run_scenario(off_axis(42, 2.5), 15, NoiseModel(), seed=3)
    assert all(s.result.detections for s in steps)
    assert not any(s.obs.present for s in steps)


def passer_in_front(passer_z: float, speed_mps: float = 1.0) -> Scenario:
    """A user standing at 2.5 m; a taller, broader person walks across between them and the
    robot, entering and leaving at the image's sides."""
    user = Person(Body(USER_H), Path(((0.0, 0.0, USER_Z),)))
    cross = 5.0 / speed_mps
    passer = Path(((0.0, -2.5, passer_z), (cross, 2.5, passer_z)))
    return Scenario(
        "passer-in-front", (user, Person(Body(PASSER_H, 1.1), passer, gait_offset=1.3)), cross
    )


def attended_ids(steps: list[Step]) -> set[int]:
    return {s.obs.track_id for s in steps[2:]}


@pytest.mark.parametrize("passer_z", [1.5, 1.7])
def test_a_passer_crossing_in_front_neither_takes_attention_nor_approaches(passer_z: float) -> None:
    steps = run_scenario(passer_in_front(passer_z), 15, NoiseModel(), seed=1)
    assert max(len(s.result.tracks) for s in steps) >= 2  # the passer was tracked
    ids = attended_ids(steps)
    assert len(ids) == 1 and -1 not in ids
    assert not any(tr.approaching for s in steps for tr in s.result.tracks)
    assert all(abs((s.obs.distance_m or 0) - 2.42) < 0.15 for s in steps[2:])


def test_paper_mode_lets_the_passer_approach_and_take_attention() -> None:
    steps = run_scenario(passer_in_front(1.6), 15, NoiseModel(), seed=1, settings=PAPER)
    assert len(attended_ids(steps)) > 1
    assert any(tr.approaching for s in steps for tr in s.result.tracks)


def walk_in_behind_a_passer(passer_z: float = 1.6) -> Scenario:
    """The user starts walking in (0.5 m/s) just as the passer crosses the axis in front."""
    walk_at = 2.5
    arrive = walk_at + (USER_Z - 0.7) / 0.5
    user = Path(((0.0, 0.0, USER_Z), (walk_at, 0.0, USER_Z), (arrive, 0.0, 0.7)))
    passer = Path(((0.0, -2.5, passer_z), (5.0, 2.5, passer_z)))
    return Scenario(
        "walk-in-behind-a-passer",
        (Person(Body(USER_H), user), Person(Body(PASSER_H, 1.1), passer, gait_offset=1.3)),
        4.5,
    )


@pytest.mark.parametrize("fps", [15, 30])
def test_a_tall_passer_in_front_leaves_the_users_height_within_5_cm(fps: int) -> None:
    steps = run_scenario(walk_in_behind_a_passer(), fps, NoiseModel(), seed=1)
    ids = attended_ids(steps)
    assert len(ids) == 1 and -1 not in ids
    user = ids.pop()
    heights = [tr.height_m for s in steps for tr in s.result.tracks if tr.id == user]
    known = [h for h in heights if h is not None]
    assert len(known) > len(steps) // 2
    assert all(abs(h - USER_H) < 0.05 for h in known)
    fired = first_approach(steps)
    assert fired is not None and 2.5 < fired <= 3.5


def test_paper_mode_loses_the_users_height_to_the_crossing() -> None:
    steps = run_scenario(walk_in_behind_a_passer(), 30, NoiseModel(), seed=1, settings=PAPER)
    user = steps[5].obs.track_id
    known = [tr.height_m for s in steps for tr in s.result.tracks if tr.id == user and tr.height_m]
    assert min(known) < USER_H - 0.05


def det(z: float, x: float, col: int, width_px: int = 120, crown: int = 300) -> Detection:
    return Detection(
        (col, crown, width_px, 720 - crown), z, x, crown, z, 1000, width_px * z / 651.55
    )


def test_a_new_track_cannot_take_attention_until_its_velocity_is_known() -> None:
    s = VisionSettings()
    tracker = Tracker(s)
    attended: int | None = None
    for i in range(10):
        tracker.update(i / 30, (det(2.4, 0.0, 580),), [1.65])
        chosen = attend(tracker.tracks, attended, s)
        attended = chosen.id if chosen else None
    user = attended
    for i in range(10, 17):  # someone much nearer appears, standing
        t = i / 30
        tracker.update(t, (det(2.4, 0.0, 580), det(1.2, -0.3, 400)), [1.65, 1.80])
        chosen = attend(tracker.tracks, attended, s)
        attended = chosen.id if chosen else None
        newcomer = next(tr for tr in tracker.tracks if tr.id != user)
        if not newcomer.velocity_known:
            assert attended == user, f"taken on frame {newcomer.hits}"
    assert attended == newcomer.id  # once known to be standing, nearer by the margin, they may


def test_an_occluded_sighting_moves_the_track_but_not_its_height() -> None:
    tracker = Tracker(VisionSettings())
    for i in range(5):
        tracker.update(i / 30, (det(2.4, 0.0, 580),), [1.65])
    assert tracker.tracks[0].heights.value == pytest.approx(1.65)
    fragment = det(2.45, 0.05, 600, width_px=50, crown=420)
    tracker.update(5 / 30, (fragment,), [1.40], [Sight(occluded=True)])
    tracker.update(6 / 30, (fragment,), [1.40])  # narrow: half the usual width
    assert tracker.tracks[0].heights.value == pytest.approx(1.65)
    assert tracker.tracks[0].z_m == pytest.approx(2.45)


def test_sights_of_a_frame() -> None:
    user, passer, edge = det(2.4, 0.0, 580), det(1.5, -0.2, 500, 100), det(2.0, -1.8, 0, 60)
    got = sights((user, passer, edge), 1280, 8)
    assert got == [Sight(occluded=True), Sight(), Sight(at_border=True)]


@pytest.mark.parametrize("at_border", [True, False])
def test_a_slice_at_the_image_side_does_not_enter_the_slopes(at_border: bool) -> None:
    """Entering the image, the visible slice's depth is its near edge: it "falls" 0.4 m in a
    second while the person walks across. Cut by the side, those frames move the track only."""
    tracker = Tracker(VisionSettings())
    for i in range(31):
        tracker.update(
            i / 30, (det(2.0 - 0.4 * i / 30, -1.6, 0, 60),), [None], [Sight(at_border=at_border)]
        )
    tr = tracker.tracks[0]
    assert tr.z_m == pytest.approx(1.6)
    assert tr.approaching is not at_border
