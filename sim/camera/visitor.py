"""A person the simulator scripts while it runs, so the world can answer the robot.

    visitor = Visitor(Body(1.72))
    visitor.arrive(t=now, z=2.5)          # walks in from the side and stops 2.5 m away
    ...                                   # the robot invites ("Can I have a hug, please?")
    visitor.walk_in(t=now)                # consents: walks up to the robot
    sim.scenario = visitor.scenario()     # CameraSim renders the updated path from now on

Each command starts at ``t`` from wherever the visitor is at ``t`` (a command given during an
earlier move cuts that move short there).
"""

from __future__ import annotations

import math

from sim.camera.body import Body
from sim.camera.scenario import Path, Person, Scenario

OFF_STAGE_X = 4.5  # beyond the camera's view at any distance the vision service considers


class Visitor:
    def __init__(self, body: Body, start: tuple[float, float] = (-OFF_STAGE_X, 2.5)) -> None:
        self.body = body
        self.waypoints: list[tuple[float, float, float]] = [(0.0, *start)]

    def position(self, t: float) -> tuple[float, float]:
        """Where the visitor's path is at ``t`` (rendering eases it over ``Path.ease_s``)."""
        return Path(tuple(self.waypoints)).waypoint_position(t)

    def move_to(self, t: float, x: float, z: float, speed_mps: float = 1.0) -> float:
        """Walk from where the visitor is at ``t`` to (x, z); returns the arrival time."""
        if speed_mps <= 0:
            raise ValueError("speed must be positive")
        here = self._cut(t)
        arrive = t + max(math.hypot(x - here[0], z - here[1]) / speed_mps, 1e-3)
        self.waypoints.append((arrive, x, z))
        return arrive

    def arrive(self, t: float, z: float = 2.5, x: float = 0.0, speed_mps: float = 1.0) -> float:
        self._cut(t)
        self.waypoints.append((t + 1e-3, -OFF_STAGE_X, z))
        return self.move_to(t + 1e-3, x, z, speed_mps)

    def walk_in(self, t: float, stop_z: float = 0.45, speed_mps: float = 1.0) -> float:
        x, _ = self.position(t)
        return self.move_to(t, x, stop_z, speed_mps)

    def leave(self, t: float, speed_mps: float = 1.0) -> float:
        x, z = self.position(t)
        return self.move_to(t, OFF_STAGE_X if x >= 0 else -OFF_STAGE_X, max(z, 1.5), speed_mps)

    def person(self) -> Person:
        return Person(self.body, Path(tuple(self.waypoints)))

    def scenario(self, duration_s: float = math.inf) -> Scenario:
        return Scenario("visitor", (self.person(),), duration_s)

    def _cut(self, t: float) -> tuple[float, float]:
        """Drop what was planned after ``t`` and pin the visitor where they are at ``t``."""
        here = self.position(t)
        self.waypoints = [w for w in self.waypoints if w[0] < t]
        self.waypoints.append((t, *here))
        return here
