"""Consent read from the attended user's distance over time (beyond the paper, which waits
for vision to see the user "start walking in" and names changing one's mind as future work).

Pure values and verdicts; ``transitions`` calls them on every observation of the attended
track while inviting or closing, and only with the consent rules on (``HugRules``).

- **Acceptance** is a sustained walk in: this observation came closer (``progress_m`` below
  the nearest so far), the user is inside ``reach_m``, and the distance has fallen at least
  ``approach_m`` from the farthest seen since the invitation. A step and a stop is not
  enough; a user already walking in when asked is accepted once inside reach; a slow walker
  is seen from the distances alone, whatever vision's ``approaching`` flag says.
- **Hesitation** while closing, before contact: rising ``retreat_m`` above the nearest seen
  (turning away, walking off) or no progress for ``stall_s`` while still farther than
  ``arrived_m`` (stopping): the arms go back to the invitation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from services.behavior.rules import HugRules


@dataclass(frozen=True)
class Approach:
    """One track's walk since the invitation.

    ``nearest_m`` is the progress anchor: the nearest distance seen, moved up again when the
    user walks back (so a return walk counts as progress); ``progress_t`` is when it last came
    down. ``moved_in``: the latest observation was progress.
    """

    farthest_m: float
    nearest_m: float
    progress_t: float
    last_m: float
    moved_in: bool = False


def start(t: float, distance_m: float) -> Approach:
    return Approach(distance_m, distance_m, t, distance_m)


def observe(a: Approach | None, t: float, distance_m: float, rules: HugRules) -> Approach:
    """The walk with one more observation of the same track."""
    if a is None:
        return start(t, distance_m)
    farthest = max(a.farthest_m, distance_m)
    if distance_m <= a.nearest_m - rules.progress_m:
        return Approach(farthest, distance_m, t, distance_m, moved_in=True)
    if distance_m >= a.nearest_m + rules.retreat_m:
        return Approach(farthest, distance_m, t, distance_m)
    return replace(a, farthest_m=farthest, last_m=distance_m, moved_in=False)


def accepts(a: Approach, rules: HugRules) -> bool:
    """A sustained walk that has just brought the user inside reach, still coming closer."""
    return a.moved_in and a.last_m <= rules.reach_m and a.farthest_m - a.last_m >= rules.approach_m


def hesitation(a: Approach, t: float, distance_m: float, rules: HugRules) -> str | None:
    """Why this observation, of the user being closed on, says they changed their mind."""
    if distance_m >= a.nearest_m + rules.retreat_m:
        return "user_turned_away"
    if distance_m <= a.nearest_m - rules.progress_m or distance_m <= rules.arrived_m:
        return None
    if t - a.progress_t >= rules.stall_s:
        return "user_stopped"
    return None


def at_chest(a: Approach | None, rules: HugRules) -> bool:
    """Last seen inside ``arrived_m``: at the robot."""
    return a is not None and a.last_m <= rules.arrived_m


def arrived(a: Approach | None, t: float, rules: HugRules) -> bool:
    """Last seen at the robot, or inside reach still walking in (progress within ``stall_s``):
    losing sight of them there is expected, they are too close for the camera (a 1.35 m
    visitor leaves the image about 0.9 m away), and someone walking off is seen retreating
    before they are lost."""
    if a is None:
        return False
    walking_in = a.last_m <= rules.reach_m and t - a.progress_t < rules.stall_s
    return at_chest(a, rules) or walking_in
