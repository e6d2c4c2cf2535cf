"""Run the vision core over a simulated camera scenario, frame by frame, without a bus."""

from __future__ import annotations

from dataclasses import dataclass

from services.vision.core import FrameResult, Observation, Rejected, VisionCore
from services.vision.settings import VisionSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Scenario


@dataclass(frozen=True)
class Step:
    t: float  # scenario time
    result: FrameResult

    @property
    def obs(self) -> Observation:
        return self.result.observation


def run_scenario(
    scenario: Scenario,
    fps: float = 30.0,
    noise: NoiseModel | None = None,
    seed: int = 0,
    until_s: float | None = None,
    settings: VisionSettings | None = None,
) -> list[Step]:
    """Every frame of the scenario (up to ``until_s``) through a fresh core."""
    sim = CameraSim(scenario, rate_hz=fps, noise=noise, seed=seed)
    core = VisionCore(settings or VisionSettings())
    steps = []
    for t in sim.times():
        if until_s is not None and t > until_s:
            break
        result = core.process(sim.frame(t))
        assert not isinstance(result, Rejected), result
        steps.append(Step(t, result))
    return steps


def first_approach(steps: list[Step]) -> float | None:
    return next((s.t for s in steps if s.obs.approaching), None)
