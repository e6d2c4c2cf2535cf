"""What a perfect depth camera would find of each person: vision's detections, from the truth.

``huggiebot sim --no-camera`` renders no depth frames. The world says instead where each of
its people stands now (``standing``, on sim/truth with label ``people``: ``fields`` and
``from_fields``), and the stand-in for vision (``sim/camera/stand_in.py``) turns that into the
detections vision's segmenter would make of a noiseless image (``detections``): the front of
the chest as the distance, the head's centre line as the lateral place, the box the body
covers in the image, and one height: the crown (what Eq. 1 measures), or none when the crown
is above the image, as near the robot it is. People outside the camera's field of view, or
nearer or farther than vision looks, are not detected; a box that reaches past the image's
side is cut at it, so vision's own occlusion rules (occlusion.py) see what they would.

What is lost against the camera: Eq. 1's noise and its bias, the segmenter's misses and its
merges of people who touch, and every failure of a real image.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from common.fields import Scalar
from services.vision.segment import Detection, Intrinsics
from sim.camera.scenario import Person

CHEST_DEPTH: Final = 0.06
"""The chest's forward half-depth per metre of height and unit of build (sim/camera/body.py):
vision's distance is the torso's front surface, not the body's centre."""
BODY_WIDTH: Final = 0.30
"""The width of shoulders and arms per metre of height and unit of build (body.py)."""
MAX_PEOPLE: Final = 7
"""SimTruth's map holds 32 items: four per person, and the count."""


@dataclass(frozen=True)
class Standing:
    """One person now, in the camera's floor frame."""

    x_m: float  # lateral, right positive
    z_m: float  # from the camera to the front of their chest
    crown_m: float  # the top of the head above the floor
    width_m: float


def standing(people: Sequence[Person], t: float) -> list[Standing]:
    """Where each person stands at scenario time ``t``."""
    out = []
    for p in people[:MAX_PEOPLE]:
        x, z = p.path.position(t)
        size = p.body.height_m * p.body.build
        out.append(Standing(x, z - CHEST_DEPTH * size, p.crown_m(t), BODY_WIDTH * size))
    return out


def fields(people: Sequence[Standing]) -> dict[str, Scalar]:
    """The people as a SimTruth map."""
    out: dict[str, Scalar] = {"people": len(people)}
    for i, p in enumerate(people[:MAX_PEOPLE]):
        out |= {
            f"p{i}_x": round(p.x_m, 4),
            f"p{i}_z": round(p.z_m, 4),
            f"p{i}_crown": round(p.crown_m, 4),
            f"p{i}_width": round(p.width_m, 4),
        }
    return out


def from_fields(given: dict[str, Scalar]) -> list[Standing]:
    """The people of a SimTruth map made by ``fields``; a map that is not one gives nobody."""
    count = given.get("people")
    if not isinstance(count, int) or not 0 <= count <= MAX_PEOPLE:
        return []
    out = []
    for i in range(count):
        values = [given.get(f"p{i}_{name}") for name in ("x", "z", "crown", "width")]
        numbers = [float(v) for v in values if isinstance(v, int | float)]
        if len(numbers) != 4:
            return []
        out.append(Standing(*numbers))
    return out


def detections(
    people: Sequence[Standing],
    k: Intrinsics,
    camera_height_m: float,
    depth_range_m: tuple[float, float],
) -> tuple[tuple[Detection, ...], tuple[float | None, ...]]:
    """The detections a noiseless image would give, with their single heights."""
    near, far = depth_range_m
    found: list[Detection] = []
    heights: list[float | None] = []
    for p in people:
        if not near <= p.z_m <= far:
            continue
        left = k.cx + k.fx * (p.x_m - p.width_m / 2) / p.z_m
        right = k.cx + k.fx * (p.x_m + p.width_m / 2) / p.z_m
        if right <= 0 or left >= k.width:
            continue
        top = k.cy + k.fy * (camera_height_m - p.crown_m) / p.z_m
        bottom = min(float(k.height), k.cy + k.fy * camera_height_m / p.z_m)
        x0, x1 = max(0, round(left)), min(k.width, round(right))
        y0 = max(0, round(top))
        box = (x0, y0, max(1, x1 - x0), max(1, round(bottom) - y0))
        crown_row = round(top) if top >= 0 else None
        found.append(
            Detection(
                bbox=box,
                distance_m=p.z_m,
                x_m=p.x_m,
                crown_row=crown_row,
                head_depth_m=p.z_m if crown_row is not None else None,
                pixels=box[2] * box[3],
                width_m=p.width_m,
            )
        )
        heights.append(p.crown_m if crown_row is not None else None)
    return tuple(found), tuple(heights)
