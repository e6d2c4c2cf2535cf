"""User height by the paper's Eq. 1, ``H = D·b/f − α·D + h_c``, and what b has to be.

Eq. 1 is similar triangles for a level camera: a point seen ``b`` pixel rows above the image's
bottom edge, at depth D, is ``D·b/f`` metres above the height the bottom edge looks at, and the
bottom edge looks ``α·D`` below the camera with ``α = (image height − ½ − c_y)/f``. For the
paper's camera (720 rows, c_y = 360, f = 651.55 px) that is 359.5/651.55 = 0.5518 — exactly
the published constant, which says the published ``b`` was measured from the top of the head
to the bottom edge of the image: their box always reached it, because their camera could not
see the legs of a user at the first detection.

So here ``b = image height − crown row``, whatever the legs do: it is the box height when the
legs are cut off (the paper's case) and stays right when the feet are visible (beyond
h_c/α = 3.1 m), where the literal box height would still subtract α·D of "hidden" legs and read
short by α·D − h_c (48 cm at 4 m). Only the crown row matters; the feet, which blur into the
floor in depth, never do.

D is the depth of the crown's plane: the median depth of the visible head plus
``head_depth_offset_m`` (the visible face is nearer than the crown by roughly half the head's
depth). With the torso's depth instead, a 1.35 m user at 1 m would read about 4 cm short.
"""

from __future__ import annotations

from collections import deque

from services.vision.segment import Detection, Intrinsics


def eq1(distance_m: float, b_px: float, f_px: float, alpha: float, camera_height_m: float) -> float:
    """Eq. 1 of the paper."""
    return distance_m * b_px / f_px - alpha * distance_m + camera_height_m


def alpha_for(k: Intrinsics) -> float:
    """The α that makes Eq. 1 exact for a level camera with these intrinsics."""
    return (k.height - 0.5 - k.cy) / k.fy


def height_of(
    d: Detection,
    k: Intrinsics,
    camera_height_m: float,
    alpha: float | None,
    head_depth_offset_m: float,
) -> float | None:
    """One Eq. 1 estimate for a detection, or None when the crown is not in view."""
    if d.crown_row is None or d.head_depth_m is None:
        return None
    depth = d.head_depth_m + head_depth_offset_m
    a = alpha_for(k) if alpha is None else alpha
    return eq1(depth, k.height - d.crown_row, k.fy, a, camera_height_m)


class HeightAverage:
    """The mean of the last ``n`` estimates; None until there are ``n`` (the paper's 5)."""

    def __init__(self, n: int) -> None:
        self.samples: deque[float] = deque(maxlen=n)

    def add(self, estimate: float | None) -> None:
        if estimate is not None:
            self.samples.append(estimate)

    @property
    def value(self) -> float | None:
        if len(self.samples) < (self.samples.maxlen or 1):
            return None
        return sum(self.samples) / len(self.samples)
