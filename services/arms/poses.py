"""The arms' poses, the embrace's waypoints and the height adaptation (Eq. 2).

Both JACO arms are mounted horizontally, their bases pointing out of the robot's sides, the
right base the mirror image of the left; so the right arm's pose mirroring a left pose q is
360° - q, joint by joint. Joint 1 is the paper's shoulder lift (larger = higher on the left
arm), joint 2 the shoulder flexion (larger = inward on the left arm), joint 3 the elbow
flexion (smaller = inward on the left arm). Poses are written for the left arm and mirrored.
"""

from __future__ import annotations

import math

import numpy as np

from services.arms.limits import ELBOW, LIFT, SHOULDER, Pose, pose
from services.arms.motion import joint_delta, wrap_deg
from services.arms.settings import ArmsSettings

REST_LEFT = (90.0, 265.0, 180.0, 0.0, 0.0, 0.0)
"""Arms hanging at the robot's sides, slightly away from its body."""
HUG_REQUEST_LEFT = (170.0, 245.0, 160.0, 0.0, 0.0, 0.0)
"""Arms raised forward and open: the paper's "hug request" (invite) pose."""
WRAP_LEFT = (265.0, 120.0)
"""Shoulder and elbow flexion half way in: the forearms lead, as a person's do."""
GOAL_LEFT = (305.0, 40.0)
"""Shoulder and elbow flexion of the embrace goal, smaller than any person (a 0.5 m
circumference still stops both joints first), so contact always happens."""
WRIST_LEFT = (0.0, 0.0, 0.0)
"""Wrist joints 4-6: the hand in line with the forearm, its flat side on the person's back."""

INWARD: Pose = pose([[0, 1, -1, 0, 0, 0], [0, -1, 1, 0, 0, 0]])
"""Sign of a joint's motion that closes the arms around the person (joints 2 and 3)."""
UP: Pose = pose([[1, 0, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0]])
"""Sign of a joint 1 motion that raises the arm."""
AT_POSE_DEG = 3.0
OPEN_DEG = 2.0
"""Raised arms no further inward than this of the hug request pose are open."""
RAISED_DEG = 20.0
"""An arm lifted this far above rest may be around a person; lower, it hangs at the side."""


def mirrored(left: tuple[float, ...] | list[float]) -> Pose:
    """Both arms from a left-arm pose: the right arm is its mirror image."""
    q = np.asarray(left, dtype=np.float64)
    return pose([q, np.mod(360.0 - q, 360.0)])


REST: Pose = mirrored(REST_LEFT)
HUG_REQUEST: Pose = mirrored(HUG_REQUEST_LEFT)


def left_shoulder_lift(height_m: float, s: ArmsSettings) -> float:
    """Eq. 2, clamped to the nearer model user outside [H_min, H_max]."""
    h = min(max(height_m, min(s.h_min_m, s.h_max_m)), max(s.h_min_m, s.h_max_m))
    span = s.h_max_m - s.h_min_m
    if span == 0:
        return s.theta_min_deg
    return s.theta_min_deg + (h - s.h_min_m) * (s.theta_max_deg - s.theta_min_deg) / span


def tallness(height_m: float, s: ArmsSettings) -> float:
    """Where the height lies between Eq. 2's model users: 0 at H_min (or below), 1 at H_max."""
    span = s.h_max_m - s.h_min_m
    if span <= 0:
        return 0.0
    return min(max((height_m - s.h_min_m) / span, 0.0), 1.0)


def lifts(height_m: float, s: ArmsSettings) -> tuple[float, float]:
    """Joint 1 of the left and right arm. The paper's pose: the left arm's lift by Eq. 2, the
    right arm ``right_lift_offset_deg`` higher. ``arm_pass_offset_deg`` more between the two
    lets the left hand pass under the right forearm behind the person's back (with the
    paper's 20° it meets it first, docs/arms.md): for the short model user the right arm goes
    up by it, for the tall one the left arm goes down by it (raising the right arm further
    there lifts it off the back), shared in proportion between them."""
    eq2 = left_shoulder_lift(height_m, s)
    share = tallness(height_m, s)
    left = eq2 - s.arm_pass_offset_deg * share
    right_up = eq2 + s.right_lift_offset_deg + s.arm_pass_offset_deg * (1.0 - share)
    return left, math.fmod(360.0 - right_up + 360.0, 360.0)


def embrace_waypoints(height_m: float, s: ArmsSettings) -> list[Pose]:
    """Hug request at the user's height, the forearms wrapping, then the goal."""
    left_lift, right_lift = lifts(height_m, s)
    out = []
    for shoulder, elbow in (HUG_REQUEST_LEFT[1:3], WRAP_LEFT, GOAL_LEFT):
        p = mirrored((left_lift, shoulder, elbow, *WRIST_LEFT))
        p[1, LIFT] = right_lift
        out.append(p)
    return out


def closure_deg(current: Pose) -> float:
    """How far the most closed involved joint is inward of the hug request pose."""
    inward = (current - HUG_REQUEST) * INWARD
    return float(inward[:, [SHOULDER, ELBOW]].max())


def clearing_pose(current: Pose) -> Pose:
    """The first step of every opening: only the joints that close on a person (shoulder and
    elbow flexion), each one that is further in than the hug request moved out to it; every
    other joint stays where it is (``opening_waypoints``)."""
    out = current.copy()
    inward = (current - HUG_REQUEST) * INWARD > 0
    for joint in (SHOULDER, ELBOW):
        out[:, joint] = np.where(inward[:, joint], HUG_REQUEST[:, joint], current[:, joint])
    return out


def opening_waypoints(current: Pose) -> list[Pose]:
    """Back out of an embrace: clear the person first (``clearing_pose``, driven at the
    joints' top speed by ``ArmController.open_from_here``), then the hug request, unless already
    open, then rest.

    The open pose keeps each arm's current lift, so the arms move straight out of the hug
    instead of sliding up or down the person's back.
    """
    out = []
    if closure_deg(current) > 2.0:
        out.append(clearing_pose(current))
        open_pose = HUG_REQUEST.copy()
        open_pose[:, LIFT] = current[:, LIFT]
        out.append(open_pose)
    out.append(REST.copy())
    return out


def at_pose(current: Pose, target: Pose) -> bool:
    return bool(np.abs(joint_delta(target, current)).max() <= AT_POSE_DEG)


def is_open(current: Pose) -> bool:
    """Around nobody: each arm hangs at the side, or is raised but no further in than the
    hug request pose."""
    raised = wrap_deg(current[:, LIFT] - REST[:, LIFT]) * UP[:, LIFT] > RAISED_DEG
    if not raised.any():
        return True
    return closure_deg(current) <= OPEN_DEG
