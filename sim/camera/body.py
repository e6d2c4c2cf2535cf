"""An articulated person made of ellipsoids, posed for standing, walking and slouching.

Proportions are fractions of the standing height H (after Drillis and Contini's segment
table): crown at H, shoulders at 0.82 H, hips at 0.50 H, knees at 0.285 H, ankles at 0.04 H.
``build`` scales widths and depths (0.8 slim … 1.3 broad), never heights.

Coordinates: the person's own frame is (side, up, forward) in metres with the origin on the
floor between the feet; ``place`` turns it into camera coordinates (x right, y down, z along
the optical axis, the camera at the origin and ``camera_height_m`` above the floor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Vec = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Body:
    """Who stands there: standing height, build, and how much they slouch."""

    height_m: float = 1.70
    build: float = 1.0
    slouch_deg: float = 0.0  # forward lean of the whole upper body about the hips
    head_bow_deg: float = 0.0  # extra forward bow of the head and neck

    def __post_init__(self) -> None:
        if not 0.5 <= self.height_m <= 2.5:
            raise ValueError(f"height_m {self.height_m} is outside 0.5-2.5 m")
        if not 0.5 <= self.build <= 2.0:
            raise ValueError(f"build {self.build} is outside 0.5-2.0")


@dataclass(frozen=True)
class Gait:
    """Where in the walking cycle the body is: phase (rad) and how strongly it walks (0-1)."""

    phase: float = 0.0
    amount: float = 0.0


@dataclass(frozen=True)
class Ellipsoid:
    """Points ``centre + axes @ u`` for ``|u| <= 1``; columns of ``axes`` are semi-axes."""

    centre: Vec
    axes: Vec

    def top(self, up: int = 1) -> float:
        """Highest coordinate along axis ``up`` (the crown of a head in the person frame)."""
        return float(self.centre[up] + np.linalg.norm(self.axes[up, :]))

    @property
    def radius(self) -> float:
        """Radius of a sphere about the centre that contains the ellipsoid."""
        return float(np.linalg.norm(self.axes, axis=0).max())


LEG_SWING_DEG = 22.0
ARM_SWING_DEG = 16.0
KNEE_FLEX_DEG = 30.0
BOB_FRACTION = 0.6  # of the geometric hip drop of straight swinging legs (knees soften it)


def _v(side: float, up: float, forward: float) -> Vec:
    return np.array([side, up, forward])


def _rot_side(angle: float) -> Vec:
    """Rotation about the side axis that tips +up toward +forward by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _basis(direction: Vec) -> Vec:
    """An orthonormal basis whose second column is ``direction`` (normalised)."""
    d = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    a = np.cross(helper, d)
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    return np.column_stack([a, d, b])


def blob(centre: Vec, side: float, up: float, forward: float) -> Ellipsoid:
    return Ellipsoid(np.asarray(centre, float), np.diag([side, up, forward]))


def limb(start: Vec, end: Vec, radius: float, overlap: float = 0.5) -> Ellipsoid:
    """An elongated ellipsoid from joint to joint, a little longer so segments join."""
    length = float(np.linalg.norm(end - start))
    basis = _basis(end - start)
    return Ellipsoid(
        (start + end) / 2, basis @ np.diag([radius, length / 2 + radius * overlap, radius])
    )


def _hang(top: Vec, length: float, swing: float) -> Vec:
    """The end of a segment of ``length`` hanging from ``top``, swung forward by ``swing``."""
    return top + length * np.array([0.0, -math.cos(swing), math.sin(swing)])


def pose(body: Body, gait: Gait = Gait()) -> list[Ellipsoid]:
    """The body's ellipsoids in its own frame (side, up, forward), feet on the floor."""
    h, w = body.height_m, body.build
    amount = min(max(gait.amount, 0.0), 1.0)
    leg = math.radians(LEG_SWING_DEG) * amount * math.sin(gait.phase)
    arm = math.radians(ARM_SWING_DEG) * amount * math.sin(gait.phase)
    hip_h = 0.50 * h
    thigh, shank = 0.215 * h, 0.245 * h
    drop = BOB_FRACTION * (thigh + shank) * (1 - math.cos(leg))
    pelvis_h = 0.53 * h - drop
    hip_pivot = np.array([0.0, pelvis_h, 0.0])

    parts: list[Ellipsoid] = []
    for side, swing, knee_phase in ((-1.0, leg, gait.phase), (1.0, -leg, gait.phase + math.pi)):
        hip = np.array([side * 0.05 * h * w, hip_h - drop, 0.0])
        knee = _hang(hip, thigh, swing)
        flex = math.radians(KNEE_FLEX_DEG) * amount * max(0.0, math.sin(knee_phase))
        ankle = _hang(knee, shank, swing - flex)
        parts.append(limb(hip, knee, 0.036 * h * w))
        parts.append(limb(knee, ankle, 0.025 * h * w))
        foot = ankle + _v(0.0, -0.015 * h, 0.045 * h)
        parts.append(blob(foot, 0.025 * h * w, 0.018 * h, 0.07 * h))
    parts.append(blob(hip_pivot, 0.095 * h * w, 0.06 * h, 0.058 * h * w))

    lean = _rot_side(math.radians(body.slouch_deg))
    chest = _v(0.0, 0.68 * h - drop, 0.0)
    upper: list[Ellipsoid] = [blob(chest, 0.105 * h * w, 0.15 * h, 0.06 * h * w)]
    for side, swing in ((-1.0, -arm), (1.0, arm)):
        shoulder = np.array([side * 0.115 * h * w, 0.805 * h - drop, 0.0])
        elbow = _hang(shoulder, 0.185 * h, swing)
        wrist = _hang(elbow, 0.145 * h, swing + math.radians(8.0) * amount)
        upper.append(limb(shoulder, elbow, 0.024 * h * w))
        upper.append(limb(elbow, wrist, 0.019 * h * w))
        upper.append(blob(_hang(wrist, 0.04 * h, swing), 0.012 * h, 0.045 * h, 0.025 * h))
    neck_base = np.array([0.0, 0.82 * h - drop, 0.0])
    bow = _rot_side(math.radians(body.head_bow_deg))
    head_part = [
        limb(neck_base, neck_base + _v(0.0, 0.06 * h, 0.0), 0.03 * h * w),
        blob(neck_base + _v(0.0, 0.118 * h, 0.008 * h), 0.044 * h, 0.062 * h, 0.055 * h),
    ]
    upper += [_about(e, neck_base, bow) for e in head_part]
    parts += [_about(e, hip_pivot, lean) for e in upper]
    return parts


def _about(e: Ellipsoid, pivot: Vec, rot: Vec) -> Ellipsoid:
    return Ellipsoid(pivot + rot @ (e.centre - pivot), rot @ e.axes)


def crown_height(parts: list[Ellipsoid]) -> float:
    """The highest point of the posed body above the floor: its apparent height."""
    return max(e.top() for e in parts)


def place(
    parts: list[Ellipsoid], x: float, z: float, yaw: float, camera_height_m: float
) -> list[Ellipsoid]:
    """Person frame → camera frame, standing at floor point (x, z), facing ``yaw``.

    ``yaw = 0`` faces the camera; ``yaw = +pi/2`` faces +x (walking to the camera's right).
    """
    forward = np.array([math.sin(yaw), 0.0, -math.cos(yaw)])
    side = np.array([math.cos(yaw), 0.0, math.sin(yaw)])
    to_camera = np.column_stack([side, [0.0, -1.0, 0.0], forward])
    origin = np.array([x, camera_height_m, z])
    return [Ellipsoid(origin + to_camera @ e.centre, to_camera @ e.axes) for e in parts]
