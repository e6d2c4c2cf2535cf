"""The public Kinova JACO2 6-DOF (j2n6s300) facts the simulated arm is built from.

Classic Denavit-Hartenberg parameters of the non-spherical (60°) wrist, from Kinova's published
DH document: each row is (d, a, alpha); the joint angle theta_i = sign_i * q_i + offset_i maps
Kinova's joint angle q (what the driver reports, degrees) onto the DH angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
