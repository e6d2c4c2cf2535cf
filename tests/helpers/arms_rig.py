"""The real controller driving the MuJoCo arms in-process, in lockstep at 100 Hz."""

from __future__ import annotations

import numpy as np

from services.arms.core import Feedback
from services.arms.limits import ARMS, Pose
from services.arms.settings import ArmsSettings
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld
from tests.helpers.fake_arms import Rig


class WorldPlant:
    """ArmsWorld seen as the controller sees the driver: fresh feedback every period."""

    def __init__(self, world: ArmsWorld) -> None:
        self.world = world

    def feedback(self) -> Feedback:
        state = self.world.joint_state()
        return Feedback(state.angles_deg, state.torques_nm, (0.0, 0.0))

    def move(self, velocities: Pose) -> None:
        for i, arm in enumerate(ARMS):
            self.world.command(arm, velocities[i])
        self.world.step()


def sim_rig(torso: Torso | None, settings: ArmsSettings | None = None, seed: int = 0) -> Rig:
    world = ArmsWorld(torso, seed=seed)
    return Rig(settings=settings or ArmsSettings(), arms=WorldPlant(world))


def world_of(rig: Rig) -> ArmsWorld:
    assert isinstance(rig.arms, WorldPlant)
    return rig.arms.world


def torques(rig: Rig) -> np.ndarray:
    return world_of(rig).joint_state().torques_nm
