"""Simulated people in front of the robot: who they are and where they walk, over time.

A person follows a path of timed floor waypoints (x to the camera's right, z away from it).
Between waypoints they move in a straight line; every change of velocity is eased over
``ease_s`` *after* the waypoint (a causal moving average of the path), so a walk that starts at
a waypoint's time really starts there and reaches full speed ``ease_s`` later.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from sim.camera.body import Body, Ellipsoid, Gait, crown_height, place, pose
from sim.camera.render import Room

Floats = npt.NDArray[np.float64]

STRIDE_M = 1.2  # floor distance of one full gait cycle (two steps) at a normal walk
FULL_GAIT_MPS = 0.9  # at and above this speed the gait swings fully


@dataclass(frozen=True)
class Path:
    """Timed waypoints ``(t, x, z)``; the person stays at the first and the last."""

    waypoints: tuple[tuple[float, float, float], ...]
    ease_s: float = 0.2

    def __post_init__(self) -> None:
        if not self.waypoints:
            raise ValueError("a path needs at least one waypoint")
        times = [w[0] for w in self.waypoints]
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError("waypoint times must increase")
        if self.ease_s <= 0:
            raise ValueError("ease_s must be positive")

    @cached_property
    def _columns(self) -> tuple[Floats, Floats, Floats, Floats]:
        t = np.array([w[0] for w in self.waypoints], float)
        x = np.array([w[1] for w in self.waypoints], float)
        z = np.array([w[2] for w in self.waypoints], float)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
        return t, x, z, arc

    def position(self, t: float) -> tuple[float, float]:
        times, x, z, _ = self._columns
        return _eased(times, x, t, self.ease_s), _eased(times, z, t, self.ease_s)

    def waypoint_position(self, t: float) -> tuple[float, float]:
        """Where the straight-line path (before easing) is at ``t``."""
        times, x, z, _ = self._columns
        return float(np.interp(t, times, x)), float(np.interp(t, times, z))

    def velocity(self, t: float) -> tuple[float, float]:
        times, x, z, _ = self._columns
        w = self.ease_s
        vx = (float(np.interp(t, times, x)) - float(np.interp(t - w, times, x))) / w
        vz = (float(np.interp(t, times, z)) - float(np.interp(t - w, times, z))) / w
        return vx, vz

    def travelled(self, t: float) -> float:
        times, _, _, arc = self._columns
        return _eased(times, arc, t, self.ease_s)


def _antiderivative(times: Floats, values: Floats, t: float) -> float:
    """∫ from times[0] to t of the piecewise-linear (flat outside) interpolation of values."""
    if t <= times[0]:
        return float(values[0] * (t - times[0]))
    seg = np.diff(times)
    areas = np.concatenate([[0.0], np.cumsum(seg * (values[:-1] + values[1:]) / 2)])
    i = int(np.searchsorted(times, t, side="right")) - 1
    if i >= len(times) - 1:
        return float(areas[-1] + values[-1] * (t - times[-1]))
    dt = t - times[i]
    slope = (values[i + 1] - values[i]) / seg[i]
    return float(areas[i] + values[i] * dt + 0.5 * slope * dt * dt)


def _eased(times: Floats, values: Floats, t: float, w: float) -> float:
    return (_antiderivative(times, values, t) - _antiderivative(times, values, t - w)) / w


@dataclass(frozen=True)
class Person:
    body: Body
    path: Path
    yaw: float | None = None  # None: face the way they walk, and the camera when standing
    gait_offset: float = 0.0  # phase (rad), so two walkers do not step in lockstep

    def speed_toward_camera(self, t: float) -> float:
        return -self.path.velocity(t)[1]

    def facing(self, t: float) -> float:
        if self.yaw is not None:
            return self.yaw
        vx, vz = self.path.velocity(t)
        if math.hypot(vx, vz) < 0.1:
            return 0.0
        return math.atan2(vx, -vz)

    def gait(self, t: float) -> Gait:
        vx, vz = self.path.velocity(t)
        amount = min(1.0, math.hypot(vx, vz) / FULL_GAIT_MPS)
        phase = 2 * math.pi * self.path.travelled(t) / STRIDE_M + self.gait_offset
        return Gait(phase=phase, amount=amount)

    def parts(self, t: float) -> list[Ellipsoid]:
        """The posed body in its own frame (side, up, forward)."""
        return pose(self.body, self.gait(t))

    def in_camera(self, t: float, camera_height_m: float) -> list[Ellipsoid]:
        x, z = self.path.position(t)
        return place(self.parts(t), x, z, self.facing(t), camera_height_m)

    def crown_m(self, t: float) -> float:
        """Apparent height now: the top of the head above the floor (lower when slouching)."""
        return crown_height(self.parts(t))


@dataclass(frozen=True)
class Scenario:
    name: str
    people: tuple[Person, ...]
    duration_s: float
    room: Room = field(default_factory=Room)
    about: str = ""


def stand(
    height_m: float = 1.70,
    z: float = 2.5,
    x: float = 0.0,
    build: float = 1.0,
    slouch_deg: float = 0.0,
    head_bow_deg: float = 0.0,
    duration_s: float = 10.0,
) -> Scenario:
    body = Body(height_m, build, slouch_deg, head_bow_deg)
    return Scenario(
        "stand",
        (Person(body, Path(((0.0, x, z),))),),
        duration_s,
        about=f"a {height_m:.2f} m person stands still {z:.1f} m in front of the robot",
    )


def walk_in(
    height_m: float = 1.70,
    start_z: float = 2.5,
    stop_z: float = 0.5,
    speed_mps: float = 1.0,
    wait_s: float = 2.0,
    x: float = 0.0,
    build: float = 1.0,
) -> Scenario:
    """Stands ``wait_s`` (time to be invited), then walks straight to the robot."""
    arrive = wait_s + (start_z - stop_z) / speed_mps
    path = Path(((0.0, x, start_z), (wait_s, x, start_z), (arrive, x, stop_z)))
    return Scenario(
        "walk-in",
        (Person(Body(height_m, build), path),),
        arrive + 2.0,
        about=f"stands at {start_z:.1f} m for {wait_s:.1f} s, then walks in at "
        f"{speed_mps:.1f} m/s (walk starts at t = {wait_s:.1f} s)",
    )


def pass_by(
    height_m: float = 1.70,
    z: float = 2.5,
    speed_mps: float = 1.0,
    x_from: float = -3.0,
    x_to: float = 3.0,
    start_s: float = 0.0,
) -> Scenario:
    """Walks sideways across the view at a constant distance, never toward the robot."""
    end = start_s + abs(x_to - x_from) / speed_mps
    path = Path(((start_s, x_from, z), (end, x_to, z)))
    return Scenario(
        "pass-by",
        (Person(Body(height_m), path),),
        end + 1.0,
        about=f"walks from x = {x_from:+.1f} m to {x_to:+.1f} m at {z:.1f} m, {speed_mps} m/s",
    )


def two_people(
    user_height_m: float = 1.65,
    passer_height_m: float = 1.85,
    user_z: float = 2.5,
    passer_z: float = 3.6,
    walk_in_at_s: float | None = 3.0,
    speed_mps: float = 1.0,
) -> Scenario:
    """A user in front; a passer-by crosses behind them; the user then walks in (or not)."""
    user_wp: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, user_z),)
    duration = 7.0
    if walk_in_at_s is not None:
        arrive = walk_in_at_s + (user_z - 0.5) / speed_mps
        user_wp = ((0.0, 0.0, user_z), (walk_in_at_s, 0.0, user_z), (arrive, 0.0, 0.5))
        duration = max(duration, arrive + 1.0)
    passer = Path(((0.0, -3.2, passer_z), (5.3, 3.2, passer_z)))
    return Scenario(
        "two-people",
        (
            Person(Body(user_height_m), Path(user_wp)),
            Person(Body(passer_height_m, 1.1), passer, gait_offset=1.3),
        ),
        duration,
        about="a user stands in front; a passer-by crosses behind them"
        + (f"; the user walks in at t = {walk_in_at_s:.1f} s" if walk_in_at_s else ""),
    )


def slouch(
    height_m: float = 1.83, slouch_deg: float = 20.0, head_bow_deg: float = 15.0, z: float = 2.5
) -> Scenario:
    """The validation study's tall user who did not stand straight while being measured."""
    s = stand(height_m, z, slouch_deg=slouch_deg, head_bow_deg=head_bow_deg)
    return Scenario("slouch", s.people, s.duration_s, about=f"{s.about}, slouching {slouch_deg}°")


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "walk-in": walk_in,
    "stand": stand,
    "pass-by": pass_by,
    "two-people": two_people,
    "slouch": slouch,
}
