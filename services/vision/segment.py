"""People in a depth image: blobs that stand up from the floor, cut apart at depth steps.

On every ``downsample``-th pixel (320 × 180 for the RealSense's 1280 × 720 at the default 4):
keep depths inside the band, drop the floor (the camera is level at a known height, so every
pixel's height above the floor is known), drop pixels next to a depth step larger than
``edge_jump_m`` (so a person standing in front of another, or of a wall, is a separate blob),
optionally drop a learnt static background, then take 8-connected components with OpenCV.
A component is a person if its size, width and top height are a person's. The crown (the top
row of the head) is then found again at full resolution, since a 4-pixel row step is 2 cm at
3 m: that row, not the coarse box, is what Eq. 1 uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from services.vision.settings import VisionSettings

Image = npt.NDArray[np.float32]
Mask = npt.NDArray[np.bool_]
DepthMM = npt.NDArray[np.uint16]

HEAD_M = 0.12  # the top this much of a blob is its head
TORSO_BAND_M = (0.30, 0.65)  # the torso lies this far below the crown, for any adult
TORSO_HALF_WIDTH_M = 0.15  # columns this close to the head's centre: the torso, not the arms
MIN_TORSO_PIXELS = 8
CROWN_ROW_PIXELS = 2  # a crown row has at least this many head pixels (and so has the next)
CROWN_BAND_M = 0.25  # head pixels are within this of the head's coarse depth
CROWN_HALF_WIDTH_M = 0.12  # look for the crown this far either side of the head's centre
GARBAGE_JUMP = 0.25  # neighbours whose depths differ by more than this fraction "jump"
GARBAGE_SHARE = 0.5  # a picture of anything has few jumps; noise has mostly jumps


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class Detection:
    """One person-like blob. Pixel values are full-resolution."""

    bbox: tuple[int, int, int, int]  # x, y, w, h
    distance_m: float  # median depth of the torso (of the whole blob when no torso is seen)
    x_m: float  # lateral position of the head's centre line, right positive
    crown_row: int | None  # first image row of the head; None when cut by the top edge
    head_depth_m: float | None  # median depth of the visible head
    pixels: int  # coarse pixels in the blob
    width_m: float = 0.0  # the blob's width at its depth (0: not measured)

    @property
    def centre_col(self) -> float:
        return self.bbox[0] + self.bbox[2] / 2


@dataclass(frozen=True)
class Segmentation:
    detections: tuple[Detection, ...]
    valid_share: float  # of coarse pixels with a depth reading in range
    jump_share: float  # of neighbouring readings, the share that differ by a large factor
    garbage: bool


class Segmenter:
    """Holds the per-image-size geometry and the optional background model."""

    def __init__(self, settings: VisionSettings) -> None:
        self.s = settings
        self._geometry_key: tuple[Any, ...] | None = None
        self._xn: Image = np.zeros(0, np.float32)
        self._yn: Image = np.zeros(0, np.float32)
        self._background: Image | None = None
        self._kernel = np.ones((3, 3), np.uint8)

    def _geometry(self, k: Intrinsics) -> None:
        key = (k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        if key == self._geometry_key:
            return
        ds = self.s.downsample
        self._xn = ((np.arange(0, k.width, ds) - k.cx) / k.fx).astype(np.float32)
        self._yn = ((np.arange(0, k.height, ds) - k.cy) / k.fy).astype(np.float32)
        self._background = None
        self._geometry_key = key

    def segment(self, depth_mm: DepthMM, k: Intrinsics) -> Segmentation:
        s, ds = self.s, self.s.downsample
        self._geometry(k)
        z = depth_mm[::ds, ::ds].astype(np.float32) * np.float32(0.001)
        valid = (z >= s.min_depth_m) & (z <= s.max_depth_m)
        above_floor = s.camera_height_m - z * self._yn[:, None]
        high = above_floor >= s.floor_margin_m
        near = cv2.dilate(np.where(valid, z, np.float32(0)), self._kernel)
        far = cv2.erode(np.where(valid, z, np.float32(1e3)), self._kernel)
        edge = valid & ((near - z > s.edge_jump_m) | (z - far > s.edge_jump_m))
        n_valid = int(valid.sum())
        jump_share, garbage = _jumpiness(z)
        mask = valid & high & ~edge
        if s.background:
            mask &= self._foreground(z, valid)
        detections: list[Detection] = []
        person = np.zeros(z.shape, bool)
        if not garbage:
            count, labels, stats, _ = cv2.connectedComponentsWithStats(
                mask.view(np.uint8), connectivity=8
            )
            for label in range(1, count):
                found = self._person(
                    label, np.asarray(labels), stats[label], z, depth_mm, k, person
                )
                if found is not None:
                    detections.append(found)
        if s.background:
            self._learn(z, valid, person)
        return Segmentation(tuple(detections), n_valid / z.size, jump_share, garbage)

    def _person(
        self,
        label: int,
        labels: npt.NDArray[np.int32],
        stat: npt.NDArray[np.int32],
        z: Image,
        depth_mm: DepthMM,
        k: Intrinsics,
        person: Mask,
    ) -> Detection | None:
        s, ds = self.s, self.s.downsample
        x0, y0, w, h, area = (int(v) for v in stat[:5])
        if area < 6:
            return None
        own = labels[y0 : y0 + h, x0 : x0 + w] == label
        zz = z[y0 : y0 + h, x0 : x0 + w]
        depth = float(np.median(zz[own]))
        px_m = ds * depth / k.fx  # metres per coarse pixel at the blob's depth
        width_m = (w + 2) * px_m  # the edge cut took a pixel off each side
        area_m2 = area * px_m * ds * depth / k.fy
        top_m = s.camera_height_m - depth * float(self._yn[y0])
        rows_m = h * ds * depth / k.fy
        reaches_bottom = y0 + h >= len(self._yn) - 1
        if not (
            s.min_width_m <= width_m <= s.max_width_m
            and s.min_top_m <= top_m <= s.max_top_m
            and area_m2 >= s.min_area_m2
            and (rows_m >= 0.5 or reaches_bottom)
        ):
            return None
        person[y0 : y0 + h, x0 : x0 + w] |= own

        head_rows = max(1, math.ceil(HEAD_M * k.fy / (depth * ds)))
        head = own[:head_rows]
        cols = np.flatnonzero(head[: min(3, head_rows)].any(axis=0))
        head_z = float(np.median(zz[:head_rows][head]))
        centre = x0 + (cols[0] + cols[-1]) / 2 if len(cols) else x0 + w / 2
        centre_full = centre * ds
        torso = self._torso_depth(own, zz, head_z, centre - x0, k)
        distance = torso if torso is not None else depth
        crown, head_depth = self._crown(depth_mm, y0 * ds, centre_full, head_z, k)
        return Detection(
            bbox=(
                x0 * ds,
                y0 * ds,
                min(w * ds, k.width - x0 * ds),
                min(h * ds, k.height - y0 * ds),
            ),
            distance_m=distance,
            x_m=distance * (centre_full - k.cx) / k.fx,
            crown_row=crown,
            head_depth_m=head_depth,
            pixels=area,
            width_m=width_m,
        )

    def _torso_depth(
        self, own: Mask, zz: Image, head_z: float, centre: float, k: Intrinsics
    ) -> float | None:
        ds = self.s.downsample
        per_row = head_z / k.fy * ds
        r0, r1 = (max(0, math.floor(m / per_row)) for m in TORSO_BAND_M)
        half = max(1, round(TORSO_HALF_WIDTH_M / (head_z / k.fx * ds)))
        c0, c1 = max(0, round(centre) - half), round(centre) + half + 1
        band = own[r0:r1, c0:c1]
        if int(band.sum()) < MIN_TORSO_PIXELS:
            return None
        return float(np.median(zz[r0:r1, c0:c1][band]))

    def _crown(
        self, depth_mm: DepthMM, coarse_top: int, centre: float, head_z: float, k: Intrinsics
    ) -> tuple[int | None, float | None]:
        """The head's first full-resolution row, and the median depth of the head below it."""
        ds = self.s.downsample
        head_rows = math.ceil(HEAD_M * k.fy / head_z)
        half = math.ceil(CROWN_HALF_WIDTH_M * k.fx / head_z) + ds
        r0 = max(0, coarse_top - 3 * ds)
        r1 = min(k.height, coarse_top + head_rows + ds)
        c0, c1 = max(0, round(centre) - half), min(k.width, round(centre) + half + 1)
        crop = depth_mm[r0:r1, c0:c1].astype(np.float32) * np.float32(0.001)
        near = (crop > 0) & (np.abs(crop - head_z) < CROWN_BAND_M)
        rows = near.sum(axis=1) >= CROWN_ROW_PIXELS
        both = rows[:-1] & rows[1:]
        if not both.any():
            return None, None
        first = int(np.argmax(both))
        if r0 + first == 0:
            return None, None  # the head may go on above the image: no crown to measure
        head = crop[first : first + head_rows][near[first : first + head_rows]]
        return r0 + first, float(np.median(head))

    def _foreground(self, z: Image, valid: Mask) -> Mask:
        bg = self._background
        if bg is None or bg.shape != z.shape:
            return np.ones(z.shape, bool)
        return (bg <= 0) | (z < bg - self.s.background_margin_m) | ~valid

    def _learn(self, z: Image, valid: Mask, person: Mask) -> None:
        """The background follows the farthest surface at once, nearer ones slowly.

        People seen in this frame do not teach it, so a user standing still stays a user; a
        person already there when the model starts is background until they move.
        """
        bg = self._background
        if bg is None or bg.shape != z.shape:
            self._background = np.where(valid, z, np.float32(0))
            return
        teach = valid & ~person
        rate = np.float32(self.s.background_rate)
        farther = teach & (z > bg)
        closer = teach & (z <= bg)
        bg[farther] = z[farther]
        bg[closer] += rate * (z[closer] - bg[closer])


def _jumpiness(z: Image) -> tuple[float, bool]:
    """Share of horizontal neighbours (both with a reading) whose depths jump, and whether
    that is so high the frame is not a picture of anything (random bytes, a broken stream)."""
    left, right = z[:, :-1], z[:, 1:]
    both = (left > 0) & (right > 0)
    pairs = int(both.sum())
    if pairs == 0:
        return 0.0, False
    jumps = both & (np.abs(left - right) > GARBAGE_JUMP * np.minimum(left, right))
    share = int(jumps.sum()) / pairs
    return share, pairs > 0.05 * z.size and share > GARBAGE_SHARE
