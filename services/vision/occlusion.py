"""Which detections show less than a whole person: behind someone nearer, or cut by the image's
side edge.

A person crossing in front of the user cuts the user's silhouette into fragments (the depth
step at the passer's outline separates them): a shoulder, half a head, the legs. Each fragment
still sits at the user's depth and lateral place, so it rightly keeps the user's track alive,
but its top row is not the user's crown: 5-frame heights fell by 22-60 cm while someone
crossed. So a fragment moves its track but never measures its height. The same goes for a
person entering at the image's side: the visible slice is narrow, its centre line is not the
person's and its torso depth is the near edge's, so its motion reads as an approach.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from services.vision.segment import Detection

NEARER_BY_M: Final = 0.3
"""Another detection at least this much nearer can hide part of this one (a depth step the
segmenter cuts at is 0.15 m; this leaves room for the torso-to-outline depth of one body)."""
NARROW_SHARE: Final = 0.6
"""A detection narrower than this share of its track's usual width is a fragment."""


@dataclass(frozen=True)
class Sight:
    """How completely one detection shows its person."""

    occluded: bool = False  # a nearer detection touches or overlaps its image box
    at_border: bool = False  # its box touches the image's left or right edge

    @property
    def whole(self) -> bool:
        return not (self.occluded or self.at_border)


CLEAR: Final = Sight()


def sights(detections: tuple[Detection, ...], image_width: int, touch_px: int) -> list[Sight]:
    """One Sight per detection. Boxes closer than ``touch_px`` columns count as touching (the
    segmenter drops the pixels next to a depth step, so touching people are a gap apart)."""
    out = []
    for d in detections:
        x0, _, w, _ = d.bbox
        at_border = x0 <= touch_px or x0 + w >= image_width - touch_px
        occluded = any(
            o.distance_m <= d.distance_m - NEARER_BY_M and _columns_touch(d, o, touch_px)
            for o in detections
            if o is not d
        )
        out.append(Sight(occluded, at_border))
    return out


def _columns_touch(a: Detection, b: Detection, gap_px: int) -> bool:
    a0, a1 = a.bbox[0], a.bbox[0] + a.bbox[2]
    b0, b1 = b.bbox[0], b.bbox[0] + b.bbox[2]
    return a0 <= b1 + gap_px and b0 <= a1 + gap_px
