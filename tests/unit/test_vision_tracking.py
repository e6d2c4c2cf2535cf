"""Several people in view (the paper's system handled one): tracks, whom to attend to, and a
passer-by behind the user."""

from __future__ import annotations

import pytest

from services.vision.height import HeightAverage
from services.vision.segment import Detection
from services.vision.settings import VisionSettings
from services.vision.tracking import Track, attend
from sim.camera.body import Body
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Path, Person, Scenario, two_people
from tests.helpers.vision_runs import first_approach, run_scenario

pytestmark = pytest.mark.unit


def test_the_user_walking_in_is_followed_while_a_passer_by_crosses_behind() -> None:
    walk_at = 3.0
    steps = run_scenario(two_people(walk_in_at_s=walk_at), 15, NoiseModel(), seed=5, until_s=4.0)
    attended = {s.obs.track_id for s in steps[2:]}
    assert len(attended) == 1 and -1 not in attended
    user = attended.pop()
    assert max(len(s.result.tracks) for s in steps) >= 2  # the passer-by was tracked too
    fired = first_approach(steps)
    assert fired is not None and walk_at < fired <= walk_at + 0.5
    for s in steps:
        others = [tr for tr in s.result.tracks if tr.id != user]
        assert not any(tr.approaching for tr in others)
    heights = [s.obs.height_m for s in steps if s.obs.height_m is not None]
    assert heights and all(abs(h - 1.65) < 0.05 for h in heights)


def test_a_passer_by_behind_a_standing_user_triggers_nothing() -> None:
    steps = run_scenario(two_people(walk_in_at_s=None), 15, NoiseModel(), seed=6, until_s=3.5)
    attended = {s.obs.track_id for s in steps[2:]}
    assert len(attended) == 1 and -1 not in attended
    assert not any(s.obs.approaching for s in steps)
    distances = [s.obs.distance_m for s in steps[2:]]
    assert all(d is not None and abs(d - 2.5) < 0.2 for d in distances)


def test_a_passer_by_crossing_in_front_does_not_take_the_users_place() -> None:
    user = Person(Body(1.65), Path(((0.0, 0.0, 2.5),)))
    passer = Person(Body(1.80, 1.1), Path(((0.0, -2.0, 1.5), (3.0, 2.0, 1.5))))
    steps = run_scenario(Scenario("front", (user, passer), 3.0), 15, NoiseModel(), seed=1)
    attended = {s.obs.track_id for s in steps[2:]}
    assert len(attended) == 1 and -1 not in attended
    assert max(len(s.result.tracks) for s in steps) >= 2
    assert not any(s.obs.approaching for s in steps)
    assert all(abs((s.obs.distance_m or 0) - 2.45) < 0.15 for s in steps[2:])


def track(id: int, x: float, z: float, hits: int = 5, vx: float = 0.0) -> Track:
    d = Detection((0, 0, 10, 10), z, x, None, None, 100)
    return Track(
        id, x, z, 0.0, 0.0, HeightAverage(5), d, hits=hits, vx_mps=vx, velocity_known=hits >= 3
    )


def test_attention_goes_to_the_closest_confirmed_person_near_the_axis() -> None:
    s = VisionSettings()
    tracks = [track(1, 0.2, 3.0), track(2, -0.4, 2.2), track(3, 2.5, 1.0), track(4, 0, 1.5, 1)]
    chosen = attend(tracks, None, s)
    assert chosen is not None and chosen.id == 2  # 3 is off to the side, 4 is unconfirmed


def test_attention_stays_unless_someone_comes_much_closer() -> None:
    s = VisionSettings()
    user, other = track(1, 0.0, 2.4), track(2, 0.3, 2.1)
    chosen = attend([user, other], 1, s)
    assert chosen is not None and chosen.id == 1
    other.z_m = 2.4 - s.switch_margin_m - 0.05
    chosen = attend([user, other], 1, s)
    assert chosen is not None and chosen.id == 2
    other.vx_mps = 1.0  # but only if they are not just walking past
    chosen = attend([user, other], 1, s)
    assert chosen is not None and chosen.id == 1


def test_nobody_near_the_axis_is_nobody() -> None:
    assert attend([track(1, 2.0, 2.0)], None, VisionSettings()) is None
