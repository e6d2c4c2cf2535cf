"""Vision's stand-in (``huggiebot sim --no-camera``) tells behavior what vision would.

The same simulated people go through the whole vision core on rendered, noisy depth frames
and through the stand-in's ideal detections and ``VisionCore.step``; behavior reads presence,
distance, height, approach, personal space and the track, and those must agree.
"""

from __future__ import annotations

import pytest

from services.vision.core import FrameResult, Observation, VisionCore
from services.vision.settings import VisionSettings
from sim.camera import ideal
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Scenario, pass_by, two_people, walk_in
from sim.camera.stand_in import CAMERA

pytestmark = pytest.mark.unit

S = VisionSettings()


def _both(scenario: Scenario) -> list[tuple[float, Observation, Observation]]:
    camera = CameraSim(scenario, 15.0, noise=NoiseModel(), seed=3)
    real, stand_in = VisionCore(S), VisionCore(S)
    out = []
    for i, t in enumerate(camera.times()):
        seen = real.process(camera.frame(t, seq=i + 1))
        assert isinstance(seen, FrameResult)
        people = ideal.from_fields(ideal.fields(ideal.standing(scenario.people, t)))
        found, heights = ideal.detections(
            people, CAMERA, S.camera_height_m, (S.min_depth_m, S.max_depth_m)
        )
        out.append(
            (t, seen.observation, stand_in.step(t, found, heights, CAMERA.width).observation)
        )
    return out


def _onset(runs: list[tuple[float, Observation, Observation]], which: int) -> float:
    return next(run[0] for run in runs if run[which].approaching)  # type: ignore[attr-defined]


@pytest.mark.parametrize("make", [walk_in, two_people], ids=["walk-in", "two people"])
def test_a_walk_in_reads_as_vision_reads_it(make: object) -> None:
    runs = _both(make())  # type: ignore[operator]
    for t, real, stand_in in runs[3:]:
        assert real.present == stand_in.present, t
        assert real.in_personal_space == stand_in.in_personal_space, t
        assert real.distance_m is not None and stand_in.distance_m is not None
        assert abs(real.distance_m - stand_in.distance_m) < 0.1, t
        if real.height_m is not None and stand_in.height_m is not None:
            assert abs(real.height_m - stand_in.height_m) < 0.03, t
    assert abs(_onset(runs, 1) - _onset(runs, 2)) <= 2 / 15.0
    ids = {stand_in.track_id for _, _, stand_in in runs if stand_in.present}
    assert len(ids) == 1, "the stand-in's user changed track"


def test_a_passer_by_is_seen_only_in_the_field_of_view_and_never_approaches() -> None:
    runs = _both(pass_by())
    seen = [t for t, _, stand_in in runs if stand_in.present]
    real = [t for t, observed, _ in runs if observed.present]
    assert seen and abs(seen[0] - real[0]) <= 0.2 and abs(seen[-1] - real[-1]) <= 0.2
    assert not any(stand_in.approaching for _, _, stand_in in runs)


def test_the_people_survive_the_truth_map_and_a_wrong_map_is_nobody() -> None:
    people = [ideal.Standing(0.25 * i, 1.0 + i, 1.5, 0.5) for i in range(ideal.MAX_PEOPLE)]
    assert ideal.from_fields(ideal.fields(people)) == people
    assert ideal.from_fields({"people": 2, "p0_x": 0.0}) == []
    assert ideal.from_fields({"people": "two"}) == []


def test_a_crown_above_the_image_gives_no_height_and_nobody_outside_the_view_is_seen() -> None:
    near = [ideal.Standing(0.0, 0.35, 2.0, 0.5), ideal.Standing(0.0, 2.0, 2.0, 0.5)]
    found, heights = ideal.detections(near, CAMERA, S.camera_height_m, (0.3, 4.5))
    assert heights == (None, 2.0) and found[0].crown_row is None
    behind, _ = ideal.detections(
        [ideal.Standing(0.0, -1.0, 1.7, 0.5), ideal.Standing(9.0, 2.0, 1.7, 0.5)],
        CAMERA,
        S.camera_height_m,
        (0.3, 4.5),
    )
    assert behind == ()
