"""Eq. 2 height adaptation, the right arm's +20° (plus the pass offset), and the poses' limits."""

from __future__ import annotations

import dataclasses

import pytest

from services.arms import poses
from services.arms.limits import outside_limits
from services.arms.settings import ArmsSettings

pytestmark = pytest.mark.unit

S = ArmsSettings()


def eq2(h: float) -> float:
    return S.theta_min_deg + (h - 1.40) * (S.theta_max_deg - S.theta_min_deg) / (1.93 - 1.40)


def right_lift_up(raw: float) -> float:
    """The right arm's joint 1, as an angle that grows upward like the left arm's."""
    return (360.0 - raw) % 360.0


@pytest.mark.parametrize(
    ("height", "expected"),
    [(1.40, eq2(1.40)), (1.66, eq2(1.66)), (1.93, eq2(1.93)), (2.00, eq2(1.93)), (1.2, eq2(1.4))],
)
def test_left_shoulder_lift_follows_eq2_clamped(height: float, expected: float) -> None:
    """The paper's pose (no pass offset): the left lift by Eq. 2, the right arm 20° higher."""
    left, right = poses.lifts(height, dataclasses.replace(S, arm_pass_offset_deg=0.0))
    assert left == pytest.approx(expected)
    assert right_lift_up(right) == pytest.approx(left + 20.0)
    assert poses.left_shoulder_lift(height, S) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("height", "right_up", "left_down"),
    [(1.40, 1.0, 0.0), (1.2, 1.0, 0.0), (1.665, 0.5, 0.5), (1.93, 0.0, 1.0), (2.00, 0.0, 1.0)],
)
def test_the_pass_offset_raises_the_right_arm_for_short_users_lowers_the_left_for_tall(
    height: float, right_up: float, left_down: float
) -> None:
    left, right = poses.lifts(height, S)
    paper = poses.left_shoulder_lift(height, S)
    assert left == pytest.approx(paper - left_down * S.arm_pass_offset_deg)
    assert right_lift_up(right) == pytest.approx(paper + 20.0 + right_up * S.arm_pass_offset_deg)
    assert right_lift_up(right) - left == pytest.approx(20.0 + S.arm_pass_offset_deg)


def test_eq2_end_points_are_the_model_users_angles() -> None:
    s = dataclasses.replace(S, theta_min_deg=120.0, theta_max_deg=180.0)
    assert poses.left_shoulder_lift(1.40, s) == pytest.approx(120.0)
    assert poses.left_shoulder_lift(1.93, s) == pytest.approx(180.0)
    assert poses.left_shoulder_lift(1.665, s) == pytest.approx(150.0)


def test_the_embrace_ends_at_the_goal_at_the_users_height() -> None:
    waypoints = poses.embrace_waypoints(1.66, S)
    goal = waypoints[-1]
    left, right = poses.lifts(1.66, S)
    assert goal[0, 0] == pytest.approx(left) and goal[1, 0] == pytest.approx(right)
    assert tuple(goal[0, 1:3]) == poses.GOAL_LEFT
    assert tuple(goal[1, 1:3]) == tuple(360.0 - v for v in poses.GOAL_LEFT)


def test_every_named_pose_is_inside_the_jaco_limits() -> None:
    for p in (poses.REST, poses.HUG_REQUEST, *poses.embrace_waypoints(1.66, S)):
        assert outside_limits(p, S.limit_margin_deg) is None


def test_the_goal_is_inward_of_the_hug_request_on_every_involved_joint() -> None:
    goal = poses.embrace_waypoints(1.66, S)[-1]
    inward = (goal - poses.HUG_REQUEST) * poses.INWARD
    assert (inward[:, 1:3] > 30).all()


def test_limits_name_the_joint_that_is_out_of_range() -> None:
    p = poses.HUG_REQUEST.copy()
    p[1, 2] = 345.0
    why = outside_limits(p, 1.0)
    assert why is not None and "right joint 3" in why and "345.0" in why
