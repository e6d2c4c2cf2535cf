"""The person's torso as the arms meet it: an upright ellipsoid sized from girth and height."""

from __future__ import annotations

import math
from dataclasses import dataclass

DEPTH_RATIO = 0.75
"""Chest depth over chest width; adult torsos are about this much flatter front to back."""
CENTER_HEIGHT_RATIO = 0.62
"""Height of the torso's widest section (the chest and mid back) over body height."""
HALF_HEIGHT_RATIO = 0.4
"""Vertical semi-axis over body height. Longer than a real torso on purpose: only the part
the arms meet matters, and there the surface should be near vertical, as a back is."""
MIN_GIRTH_M, MAX_GIRTH_M = 0.5, 1.6
MIN_HEIGHT_M, MAX_HEIGHT_M = 1.0, 2.3


def ellipse_perimeter(a: float, b: float) -> float:
    """Ramanujan's approximation (error far below a millimetre at these sizes)."""
    h = ((a - b) / (a + b)) ** 2
    return math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))


@dataclass(frozen=True)
class Torso:
    """Where and how large the person's torso is, in the robot's frame (x forward, z up).

    girth_m: circumference around the chest at hug height (0.7-1.3 m covers most adults).
    height_m: body height; places the torso vertically.
    gap_m: space between the robot's chest and the front of the person's torso.
    """

    girth_m: float = 1.0
    height_m: float = 1.70
    gap_m: float = 0.0

    def __post_init__(self) -> None:
        if not MIN_GIRTH_M <= self.girth_m <= MAX_GIRTH_M:
            raise ValueError(f"girth {self.girth_m} m outside {MIN_GIRTH_M}-{MAX_GIRTH_M} m")
        if not MIN_HEIGHT_M <= self.height_m <= MAX_HEIGHT_M:
            raise ValueError(f"height {self.height_m} m outside {MIN_HEIGHT_M}-{MAX_HEIGHT_M} m")
        if not 0.0 <= self.gap_m <= 1.0:
            raise ValueError(f"gap {self.gap_m} m outside 0-1 m")

    @property
    def half_width_m(self) -> float:
        """Semi-axis across the body, from the girth (perimeter scales linearly)."""
        return self.girth_m / ellipse_perimeter(1.0, DEPTH_RATIO)

    @property
    def half_depth_m(self) -> float:
        return self.half_width_m * DEPTH_RATIO

    @property
    def half_length_m(self) -> float:
        return self.height_m * HALF_HEIGHT_RATIO

    @property
    def center_z_m(self) -> float:
        return self.height_m * CENTER_HEIGHT_RATIO
