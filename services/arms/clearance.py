"""How far apart the two arms are, from their forward kinematics, and which closing joint
would push one arm into the other.

Around a slim person the forearms wrap further than the hug's geometry allows: the left hand,
which rides below the right arm (the right sits ``right_lift_offset_deg`` higher), reaches the
right arm's wrist or upper arm before the left arm meets the person's back. The joint torques
cannot tell an arm from a back, and pushing on in the real arms would press metal on metal or
read as a lean-back; so a closing joint whose next step inward would bring the arms closer
than the clearance stops there, as it would on the body.

Each arm is its DH polyline (``common.jaco.arm_points``) with a capsule of the link's padded
radius around every segment, the shapes the simulated arms are built from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from common import jaco
from services.arms.limits import ARMS, INVOLVED, Pose

PADDED_RADIUS_M = (0.045, 0.055, 0.05, 0.05, 0.04, 0.045)
"""Each link's radius with HuggieBot's foam on the upper arm and forearm (links 1-6)."""
EXCLUDED_LINKS = frozenset({(0, 0)})
"""(left, right) zero-based link pairs never checked: the first links sit side by side on the
robot's frame, 8 cm apart, closer than their radii by construction."""
NO_GAP_M = 1.0
"""The clearance reported when there is nothing to measure."""

_Array = np.ndarray[Any, Any]


def _capsules(arm: int, angles_deg: _Array) -> tuple[_Array, _Array, _Array, _Array]:
    """Segment starts, ends, radii and link indices of one arm (zero-length segments left out)."""
    points = jaco.arm_points(ARMS[arm], angles_deg)
    starts, ends = points[:-1], points[1:]
    links = np.repeat(np.arange(jaco.JOINTS), 2)
    keep = np.linalg.norm(ends - starts, axis=1) > 1e-6
    radii = np.asarray(PADDED_RADIUS_M)[links]
    return starts[keep], ends[keep], radii[keep], links[keep]


def _segment_distances(p1: _Array, q1: _Array, p2: _Array, q2: _Array) -> _Array:
    """Closest distance between segments p1-q1 and p2-q2, broadcast over leading axes
    (Ericson, Real-Time Collision Detection, 5.1.9; neither segment is degenerate here)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.maximum(denom, 1e-12), 0, 1), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    gap = p1 + d1 * s[..., None] - (p2 + d2 * t[..., None])
    return np.asarray(np.linalg.norm(gap, axis=-1))


def clearance_m(angles_deg: Pose) -> float:
    """The gap between the two arms' padded surfaces (m; negative: they overlap)."""
    ls, le, lr, ll = _capsules(0, angles_deg[0])
    rs, re, rr, rl = _capsules(1, angles_deg[1])
    gaps = _segment_distances(ls[:, None], le[:, None], rs[None], re[None])
    gaps = gaps - lr[:, None] - rr[None]
    for left_link, right_link in EXCLUDED_LINKS:
        gaps[np.ix_(ll == left_link, rl == right_link)] = NO_GAP_M
    return float(min(gaps.min(), NO_GAP_M))


def crossing_joints(
    angles_deg: Pose,
    moving: np.ndarray,
    inward: Pose,
    lookahead_deg: float,
    min_clearance_m: float,
) -> tuple[list[tuple[int, int]], float]:
    """The involved joints still closing (``moving``) whose next ``lookahead_deg`` inward would
    leave less than ``min_clearance_m`` between the arms and narrow it, and the clearance now.

    A joint whose inward motion widens the gap keeps closing, so a hand that has slipped past
    the other arm is not stopped by it."""
    now = clearance_m(angles_deg)
    out: list[tuple[int, int]] = []
    if now > min_clearance_m + 0.1:
        return out, now
    for arm, joint in INVOLVED:
        if not moving[arm, joint]:
            continue
        probe = angles_deg.copy()
        probe[arm, joint] += lookahead_deg * inward[arm, joint]
        ahead = clearance_m(probe)
        if ahead < min_clearance_m and ahead < now:
            out.append((arm, joint))
    return out, now
