"""The simulated depth camera: articulated people, rendered and made noisy like a RealSense."""

from sim.camera.body import Body
from sim.camera.camera import CameraSim, PersonTruth
from sim.camera.noise import NoiseModel
from sim.camera.render import REALSENSE, Intrinsics, Room
from sim.camera.scenario import SCENARIOS, Path, Person, Scenario
from sim.camera.visitor import Visitor

__all__ = [
    "REALSENSE",
    "SCENARIOS",
    "Body",
    "CameraSim",
    "Intrinsics",
    "NoiseModel",
    "Path",
    "Person",
    "PersonTruth",
    "Room",
    "Scenario",
    "Visitor",
]
