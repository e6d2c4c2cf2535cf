"""Approach detection (refined G4): fires soon after a walk toward the robot starts, never for
someone standing or walking past; personal space and "gone"."""

from __future__ import annotations

from dataclasses import replace

import pytest

from services.vision.segment import Detection
from services.vision.settings import VisionSettings
from services.vision.tracking import Tracker
from sim.camera.noise import NoiseModel
from sim.camera.scenario import pass_by, stand, walk_in
from tests.helpers.vision_runs import first_approach, run_scenario

pytestmark = pytest.mark.unit

WALK_STARTS_S = 1.0


@pytest.mark.parametrize("fps", [15, 30])
def test_a_1_mps_walk_in_is_seen_within_half_a_second(fps: int) -> None:
    scenario = walk_in(1.70, start_z=2.5, wait_s=WALK_STARTS_S, speed_mps=1.0)
    steps = run_scenario(scenario, fps, NoiseModel(), seed=fps, until_s=WALK_STARTS_S + 0.7)
    fired = first_approach(steps)
    assert fired is not None
    assert WALK_STARTS_S < fired <= WALK_STARTS_S + 0.5
    attended = {s.obs.track_id for s in steps if s.obs.present}
    assert len(attended) == 1
    assert all(s.obs.in_personal_space for s in steps[2:])  # users start at 2.5 m < 2.6 m


def test_standing_still_never_approaches() -> None:
    steps = run_scenario(stand(1.65, 2.4, duration_s=2.0), 30, NoiseModel(), seed=1)
    assert all(s.obs.present for s in steps[2:])
    assert not any(s.obs.approaching for s in steps)
    assert max(abs(s.obs.speed_mps) for s in steps) < 0.1


@pytest.mark.parametrize("z", [1.5, 2.5])
def test_walking_past_sideways_never_approaches(z: float) -> None:
    steps = run_scenario(pass_by(1.75, z=z, speed_mps=1.2, x_from=-2.0, x_to=2.0), 15, NoiseModel())
    seen = [s for s in steps if s.obs.present]
    assert len(seen) > 10  # the passer-by was in view, and attended, while central
    assert not any(s.obs.approaching for s in steps)


def test_leaving_the_view_is_gone_after_the_track_timeout() -> None:
    s = VisionSettings()
    steps = run_scenario(pass_by(1.70, z=2.0, speed_mps=1.5, x_from=0.0, x_to=4.5), 15)
    last_seen = max(st.t for st in steps if st.result.detections)
    after = [st for st in steps if st.t > last_seen + s.track_timeout_s + 0.1]
    assert after and not any(st.obs.present for st in after)
    assert all(st.obs.track_id == -1 and st.obs.distance_m is None for st in after)


def detection(z: float, x: float = 0.0) -> Detection:
    return Detection((600, 200, 80, 520), z, x, 200, z, 1000)


def feed(tracker: Tracker, zs: list[float], fps: float = 30.0) -> list[tuple[bool, bool]]:
    """(approaching, in personal space) of the one track after each distance."""
    out = []
    for i, z in enumerate(zs):
        tracker.update(i / fps, (detection(z),), [None])
        tr = tracker.tracks[0]
        out.append((tr.approaching, tr.in_personal_space))
    return out


def test_approach_needs_the_speed_for_enough_frames_and_ends_when_the_user_stops() -> None:
    s = VisionSettings()
    tracker = Tracker(s)
    zs = [2.5] * 10 + [2.5 - 0.8 * i / 30 for i in range(1, 16)]
    zs += [zs[-1]] * 15
    flags = [a for a, _ in feed(tracker, zs)]
    assert not any(flags[:10])
    started = flags.index(True)
    assert 10 + s.approach_frames <= started <= 10 + 15
    assert not flags[-1]  # stopped: no longer approaching


def test_personal_space_has_hysteresis() -> None:
    s = replace(VisionSettings(), personal_space_m=2.6, personal_space_hysteresis_m=0.15)
    tracker = Tracker(s)
    zs = [3.0, 2.9, 2.7, 2.59, 2.65, 2.7, 2.74, 2.76, 2.8]
    inside = [p for _, p in feed(tracker, zs, fps=2.0)]
    assert inside == [False, False, False, True, True, True, True, False, False]


@pytest.mark.parametrize("fps", [3, 5])
def test_a_walk_in_is_still_seen_when_a_loaded_vision_gets_few_frames(fps: int) -> None:
    """Fewer frames than the speed window holds (a busy machine drops them): the slope falls
    back to the last frames, so the walk is seen later but seen; standing still still is not."""
    scenario = walk_in(1.70, start_z=2.5, wait_s=WALK_STARTS_S, speed_mps=1.0)
    steps = run_scenario(scenario, fps, NoiseModel(), seed=fps, until_s=WALK_STARTS_S + 2.0)
    fired = first_approach(steps)
    assert fired is not None
    assert WALK_STARTS_S < fired <= WALK_STARTS_S + 1.5
    still = run_scenario(stand(1.65, 2.4, duration_s=4.0), fps, NoiseModel(), seed=1)
    assert not any(s.obs.approaching for s in still)


def test_a_brisk_walk_in_at_2_5_fps_keeps_one_track() -> None:
    """0.8 m between frames, past the per-frame gate: the gate grows with the time unseen."""
    scenario = walk_in(1.70, start_z=2.5, wait_s=WALK_STARTS_S, speed_mps=2.0)
    steps = run_scenario(scenario, 2.5, NoiseModel(), seed=3, until_s=WALK_STARTS_S + 1.6)
    assert len({s.obs.track_id for s in steps if s.obs.present}) == 1
    assert first_approach(steps) is not None
