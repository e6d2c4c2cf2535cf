"""The public Kinova JACO2 6-DOF (j2n6s300) facts, where HuggieBot mounts its two, and the
forward kinematics of both.

Classic Denavit-Hartenberg parameters of the non-spherical (60°) wrist, from Kinova's published
DH document: each row is (d, a, alpha); the joint angle theta_i = sign_i * q_i + offset_i maps
Kinova's joint angle q (what the driver reports, degrees) onto the DH angle. The simulator
builds its MuJoCo arms from this table (sim/arms/model.py) and the viewer draws them with
``arm_points``, so both agree by construction.

Robot frame: x forward (toward the person), y to the robot's left, z up, origin on the floor
under the shoulders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

D1 = 0.2755
D2 = 0.41
D3 = 0.2073
D4 = 0.0741
D5 = 0.0741
D6 = 0.160
E2 = 0.0098
WRIST_DEG = 60.0

_AA = math.radians(WRIST_DEG / 2)
_K = math.sin(_AA) / math.sin(2 * _AA)
D4B = D3 + _K * D4
D5B = _K * D4 + _K * D5
D6B = _K * D5 + D6


@dataclass(frozen=True)
class DHRow:
    d: float
    a: float
    alpha: float  # radians
    sign: int  # theta = sign * q + offset
    offset_deg: float


DH: tuple[DHRow, ...] = (
    DHRow(D1, 0.0, math.pi / 2, -1, 0.0),
    DHRow(0.0, D2, math.pi, 1, -90.0),
    DHRow(-E2, 0.0, math.pi / 2, 1, 90.0),
    DHRow(-D4B, 0.0, 2 * _AA, 1, 0.0),
    DHRow(-D5B, 0.0, 2 * _AA, 1, -180.0),
    DHRow(-D6B, 0.0, math.pi, 1, 90.0),
)

JOINTS = 6
POSITION_LIMITS_DEG: tuple[tuple[float, float] | None, ...] = (
    None,
    (47.0, 313.0),
    (19.0, 341.0),
    None,
    None,
    None,
)
"""Joints 1 and 4-6 turn without end; 2 and 3 stop at their mechanical limits."""
VELOCITY_LIMITS_DPS = (36.0, 36.0, 36.0, 48.0, 48.0, 48.0)
PEAK_TORQUE_NM = (30.5, 30.5, 30.5, 6.8, 6.8, 6.8)
LINK_MASS_KG = (0.75, 0.99, 0.67, 0.43, 0.43, 0.73)
"""Moving links 1-6 (the last with the three-finger hand), close to Kinova's published masses."""

SHOULDER_Z_M = 1.30
"""Height of the arms' base axes (HuggieBot is adult-sized; its camera is at 1.73 m)."""
BASE_Y_M = 0.04
"""Each base's mounting plate sits this far to the side of the robot's centre plane."""


@dataclass(frozen=True)
class Mount:
    """Where one arm's base sits and how it is turned (rows: the base's x, y, z axes)."""

    position: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]

    def rotation(self) -> np.ndarray[Any, Any]:
        """The base frame's rotation in the robot frame (columns: its x, y, z axes)."""
        return np.array(self.axes, dtype=float).T


MOUNTS = {
    "left": Mount((0.0, BASE_Y_M, SHOULDER_Z_M), ((1, 0, 0), (0, 0, -1), (0, 1, 0))),
    "right": Mount((0.0, -BASE_Y_M, SHOULDER_Z_M), ((-1, 0, 0), (0, 0, -1), (0, -1, 0))),
}
"""Mounted horizontally, as on HuggieBot: each base axis (joint 1) points sideways out of the
robot, so joint 1 lifts the whole arm. The right base is the left one mirrored in the x-z plane
and made right-handed again, so a left pose q mirrors the right pose 360° - q."""


def _rot_z(angle: float) -> np.ndarray[Any, Any]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(angle: float) -> np.ndarray[Any, Any]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def arm_points(arm: str, angles_deg: Any) -> np.ndarray[Any, Any]:
    """The arm as a polyline in the robot frame (m): the base, then for each link the end of
    its d segment and of its a segment (the next joint; the last is the hand).

    Shape (1 + 2 * JOINTS, 3). Each link is Rz(theta) Tz(d) Tx(a) Rx(alpha), theta from q.
    """
    q = np.asarray(angles_deg, dtype=float).reshape(JOINTS)
    mount = MOUNTS[arm]
    rotation = mount.rotation()
    origin = np.asarray(mount.position, dtype=float)
    points = [origin]
    for row, qi in zip(DH, q, strict=True):
        rotation = rotation @ _rot_z(math.radians(row.sign * qi + row.offset_deg))
        elbow = origin + rotation @ np.array([0.0, 0.0, row.d])
        origin = elbow + rotation @ np.array([row.a, 0.0, 0.0])
        points.extend((elbow, origin))
        rotation = rotation @ _rot_x(row.alpha)
    return np.stack(points)


def hand_position(arm: str, angles_deg: Any) -> np.ndarray[Any, Any]:
    """Where the hand (the end of link 6) is in the robot frame (m)."""
    return np.asarray(arm_points(arm, angles_deg)[-1])
