"""Approach as a sustained fall of distance (issue 11): slow walkers are seen, one step and a
standing person's noise are not; ``paper_mode`` keeps v3.0's speed threshold."""

from __future__ import annotations

from dataclasses import replace

import pytest

from services.vision.settings import VisionSettings
from sim.camera.body import Body
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Path, Person, Scenario, stand, walk_in
from tests.helpers.vision_runs import first_approach, run_scenario

pytestmark = pytest.mark.unit

PAPER = replace(VisionSettings(), paper_mode=True)
WALK_STARTS_S = 1.0


@pytest.mark.parametrize("speed_mps", [0.2, 0.25])
def test_a_slow_walk_in_is_approaching(speed_mps: float) -> None:
    scenario = walk_in(1.70, start_z=2.5, wait_s=WALK_STARTS_S, speed_mps=speed_mps)
    steps = run_scenario(scenario, 15, NoiseModel(), seed=4, until_s=WALK_STARTS_S + 2.5)
    fired = first_approach(steps)
    assert fired is not None and WALK_STARTS_S < fired <= WALK_STARTS_S + 2.0
    after = [s.obs.approaching for s in steps if s.t >= fired]
    assert all(after)  # and stays so while they keep walking
    assert len({s.obs.track_id for s in steps if s.obs.present}) == 1


def test_paper_mode_does_not_see_a_0_25_mps_walker() -> None:
    scenario = walk_in(1.70, start_z=2.5, wait_s=WALK_STARTS_S, speed_mps=0.25)
    steps = run_scenario(
        scenario, 15, NoiseModel(), seed=4, until_s=WALK_STARTS_S + 2.5, settings=PAPER
    )
    assert first_approach(steps) is None


def one_step(length_m: float = 0.2, speed_mps: float = 1.0) -> Scenario:
    end = WALK_STARTS_S + length_m / speed_mps
    path = Path(((0.0, 0.0, 2.5), (WALK_STARTS_S, 0.0, 2.5), (end, 0.0, 2.5 - length_m)))
    return Scenario("one-step", (Person(Body(1.70), path),), end + 2.0)


@pytest.mark.parametrize("fps", [15, 30])
def test_one_step_toward_the_robot_is_not_an_approach(fps: int) -> None:
    steps = run_scenario(one_step(), fps, NoiseModel(), seed=2)
    assert not any(s.obs.approaching for s in steps)


def test_paper_mode_takes_one_step_for_an_approach() -> None:
    steps = run_scenario(one_step(), 30, NoiseModel(), seed=2, settings=PAPER)
    assert first_approach(steps) is not None


@pytest.mark.parametrize(("z", "seed"), [(1.0, 0), (2.5, 1), (3.5, 2)])
def test_standing_still_in_the_cameras_noise_never_approaches(z: float, seed: int) -> None:
    """Noise grows with the square of depth (22 mm at 3 m): at 3.5 m a standing person's
    distance wanders by a few centimetres, far from the fall an approach needs."""
    steps = run_scenario(stand(1.65, z, duration_s=3.0), 30, NoiseModel(), seed=seed)
    assert all(s.obs.present for s in steps[2:])
    assert not any(s.obs.approaching for s in steps)


def test_a_walker_who_stops_is_no_longer_approaching() -> None:
    scenario = walk_in(1.70, start_z=2.5, stop_z=1.5, wait_s=WALK_STARTS_S, speed_mps=0.5)
    steps = run_scenario(scenario, 15, NoiseModel(), seed=5)
    fired = first_approach(steps)
    assert fired is not None and fired < WALK_STARTS_S + 2.0
    arrived = WALK_STARTS_S + 2.0
    assert not any(s.obs.approaching for s in steps if s.t > arrived + 0.6)
