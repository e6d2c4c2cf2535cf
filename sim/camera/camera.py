"""The simulated RealSense: a scenario in, DepthFrames (and the ground truth) out.

    sim = CameraSim(walk_in(), rate_hz=30)
    frame = sim.frame(1.5)            # the DepthFrame the camera takes 1.5 s into the scenario
    for frame in sim.frames(): ...    # every frame of the scenario at the rate

A frame's ``t`` is ``start_time + scenario time``; the noise of a frame is seeded by the seed
and that time, so the same call always gives the same image.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from common.fields import Scalar
from common.messages import DepthFrame, SimTruth
from sim.camera.body import Ellipsoid
from sim.camera.noise import Depth, DepthMM, NoiseModel, add_noise, to_millimetres
from sim.camera.render import REALSENSE, Intrinsics, Renderer
from sim.camera.scenario import Scenario

MAX_TRUTH_PEOPLE = 4  # SimTruth carries a small map: the first few people only


@dataclass(frozen=True)
class PersonTruth:
    x_m: float
    z_m: float
    height_m: float  # standing height
    crown_m: float  # what is really highest now (lower when slouching or mid-stride)
    speed_toward_mps: float


class CameraSim:
    def __init__(
        self,
        scenario: Scenario,
        rate_hz: float = 30.0,
        noise: NoiseModel | None = None,
        seed: int = 0,
        intrinsics: Intrinsics = REALSENSE,
        start_time: float = 0.0,
    ) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.scenario = scenario
        self.rate_hz = rate_hz
        self.noise = noise
        self.seed = seed
        self.k = intrinsics
        self.start_time = start_time
        self.renderer = Renderer(intrinsics, scenario.room)

    def bodies(self, t: float) -> list[Ellipsoid]:
        h = self.scenario.room.camera_height_m
        return [part for p in self.scenario.people for part in p.in_camera(t, h)]

    def depth_m(self, t: float) -> Depth:
        """The perfect depth image at scenario time ``t`` (metres, ``inf`` = nothing)."""
        return self.renderer.render(self.bodies(t))

    def depth_mm(self, t: float, clean: Depth | None = None) -> DepthMM:
        """What the camera reports at ``t``; pass ``clean`` to re-noise an image rendered once."""
        depth = self.depth_m(t) if clean is None else clean
        if self.noise is None:
            return to_millimetres(depth)
        rng = np.random.default_rng([self.seed, round(t * 1e6)])
        return add_noise(depth, self.k.fx, self.noise, rng)

    def frame(self, t: float, seq: int | None = None, clean: Depth | None = None) -> DepthFrame:
        k = self.k
        return DepthFrame(
            seq=round(t * self.rate_hz) + 1 if seq is None else seq,
            t=self.start_time + t,
            depth_mm=self.depth_mm(t, clean),
            fx=k.fx,
            fy=k.fy,
            cx=k.cx,
            cy=k.cy,
        )

    def times(self) -> Iterator[float]:
        """Every frame time of the scenario (an endless one: call ``frame(t)`` instead)."""
        if not math.isfinite(self.scenario.duration_s):
            raise ValueError(f"scenario {self.scenario.name!r} never ends; call frame(t)")
        n = int(self.scenario.duration_s * self.rate_hz)
        return (i / self.rate_hz for i in range(n + 1))

    def frames(self) -> Iterator[DepthFrame]:
        return (self.frame(t, seq=i + 1) for i, t in enumerate(self.times()))

    def truth(self, t: float) -> list[PersonTruth]:
        out = []
        for p in self.scenario.people:
            x, z = p.path.position(t)
            out.append(PersonTruth(x, z, p.body.height_m, p.crown_m(t), p.speed_toward_camera(t)))
        return out

    def truth_message(self, t: float, seq: int) -> SimTruth:
        fields: dict[str, Scalar] = {"people": len(self.scenario.people)}
        for i, p in enumerate(self.truth(t)[:MAX_TRUTH_PEOPLE]):
            fields |= {
                f"p{i}_x_m": round(p.x_m, 4),
                f"p{i}_z_m": round(p.z_m, 4),
                f"p{i}_height_m": p.height_m,
                f"p{i}_crown_m": round(p.crown_m, 4),
                f"p{i}_speed_mps": round(p.speed_toward_mps, 4),
            }
        return SimTruth(seq=seq, t=self.start_time + t, label="camera", fields=fields)
