"""Analytic depth rendering of ellipsoids, a floor and a back wall, vectorised with numpy.

A pixel (u, v) looks along the ray ``t · ((u − cx)/fx, (v − cy)/fy, 1)``: with a unit z
component the ray parameter *is* the depth a RealSense reports (distance along the optical
axis, not along the ray). Each ellipsoid is intersected only inside the image rectangle its
bounding sphere projects to, so a frame costs about the pixels the people cover.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim.camera.body import Ellipsoid

Depth = npt.NDArray[np.float32]


@dataclass(frozen=True)
class Intrinsics:
    width: int = 1280
    height: int = 720
    fx: float = 651.55
    fy: float = 651.55
    cx: float = 640.0
    cy: float = 360.0


REALSENSE = Intrinsics()  # the paper's camera: 1280 x 720, f = 651.55 px, centred


@dataclass(frozen=True)
class Room:
    """What stands behind the people: the floor (camera parallel to it) and a back wall."""

    camera_height_m: float = 1.73
    floor: bool = True
    wall_m: float | None = 6.0


class Renderer:
    """Renders depth images (metres, float32, 0 = nothing within range) for one camera."""

    def __init__(self, intrinsics: Intrinsics = REALSENSE, room: Room = Room()) -> None:
        self.k = intrinsics
        self.room = room
        self.xn = ((np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        self.yn = ((np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy).astype(
            np.float32
        )
        self._background = self._room_depth()

    def _room_depth(self) -> Depth:
        k, room = self.k, self.room
        far = np.float32(room.wall_m if room.wall_m is not None else np.inf)
        depth = np.full((k.height, k.width), far, np.float32)
        if room.floor:
            below = self.yn > 0
            floor = np.full(k.height, np.inf, np.float32)
            floor[below] = room.camera_height_m / self.yn[below]
            depth = np.minimum(depth, floor[:, None])
        return depth

    def render(self, parts: Iterable[Ellipsoid]) -> Depth:
        """Depth of the nearest surface per pixel; ``inf`` where nothing is hit."""
        depth = self._background.copy()
        for e in parts:
            self._draw(depth, e)
        return depth

    def _draw(self, depth: Depth, e: Ellipsoid) -> None:
        box = self._screen_box(e)
        if box is None:
            return
        u0, u1, v0, v1 = box
        m = np.linalg.inv(e.axes).astype(np.float32)
        mc = (m @ e.centre.astype(np.float32)).astype(np.float32)
        x = self.xn[u0:u1][None, :]
        y = self.yn[v0:v1][:, None]
        q0 = m[0, 0] * x + m[0, 1] * y + m[0, 2]
        q1 = m[1, 0] * x + m[1, 1] * y + m[1, 2]
        q2 = m[2, 0] * x + m[2, 1] * y + m[2, 2]
        a = q0 * q0 + q1 * q1 + q2 * q2
        b = q0 * mc[0] + q1 * mc[1] + q2 * mc[2]
        c = float(mc @ mc) - 1.0
        disc = b * b - a * c
        hit = disc > 0
        t = np.where(hit, (b - np.sqrt(np.where(hit, disc, 0))) / a, np.inf)
        t = np.where(t > 0, t, np.inf).astype(np.float32)
        view = depth[v0:v1, u0:u1]
        np.minimum(view, t, out=view)

    def _screen_box(self, e: Ellipsoid) -> tuple[int, int, int, int] | None:
        k = self.k
        r = e.radius
        x, y, z = (float(c) for c in e.centre)
        if z + r <= 0.05:
            return None
        if z - r <= 0.05:
            return 0, k.width, 0, k.height
        near, far = z - r, z + r
        us = [k.cx + k.fx * (x + s * r) / d for s in (-1, 1) for d in (near, far)]
        vs = [k.cy + k.fy * (y + s * r) / d for s in (-1, 1) for d in (near, far)]
        u0, u1 = max(0, math.floor(min(us))), min(k.width, math.ceil(max(us)) + 1)
        v0, v1 = max(0, math.floor(min(vs))), min(k.height, math.ceil(max(vs)) + 1)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1
