"""Closing on a body: each involved joint stops where its torque says it met the person, a
joint whose next step would push one arm into the other is held short of it (``clearance``),
and the embrace is closed once all four have stopped or are held (or the goal is reached)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.fields import Scalar
from common.messages import ArmPhase
from services.arms import poses
from services.arms.clearance import clearance_m, crossing_joints
from services.arms.limits import INVOLVED, SHAPE, joint_label
from services.arms.motion import BLEND_DEG

if TYPE_CHECKING:
    from services.arms.core import ArmController


ARM_ARM = "arm_arm"
"""The ``closed`` event's ``reason`` when a joint stopped on the other arm, not the body."""


def _hold(c: ArmController, arm: int, joint: int, offset_deg: float) -> None:
    """Stop one joint's reference where the joint is now (plus ``offset_deg`` inward)."""
    ref = c.reference()
    mask = np.zeros(SHAPE, dtype=bool)
    mask[arm, joint] = True
    hold = ref.p.copy()
    hold[arm, joint] = c.measured()[arm, joint] + offset_deg * poses.INWARD[arm, joint]
    ref.reset(hold, mask)


def _stop(c: ArmController, arm: int, joint: int, offset_deg: float) -> str:
    """Stop one joint on the body; its label."""
    m = c.motion
    at = c.measured()[arm, joint]
    m.on_body[arm, joint] = True
    _hold(c, arm, joint, offset_deg)
    label = joint_label(arm, joint)
    m.stop_detail[f"{label}_deg"] = round(float(at), 2)
    m.stop_detail[f"{label}_stopped"] = True
    return label


def step(c: ArmController, now: float) -> None:
    """One control period of closing: stop the joints that met the body, pause those that
    would push one arm into the other (until the other arm has moved on), move on."""
    ref, m = c.reference(), c.motion
    for arm, joint, mean in c.contact.update(c.feedback.torques, c.feedback.new_readings):
        if m.on_body[arm, joint]:
            continue
        m.paused[arm, joint] = False
        label = _stop(c, arm, joint, c.s.final_offset_deg)
        m.stop_detail[f"{label}_nm"] = round(mean, 2)
    if c.s.arm_clearance_m > 0:
        _keep_arms_apart(c)
    held = m.on_body | m.paused
    moving = ~held
    if len(m.waypoints) > 1 and ref.near(BLEND_DEG, moving):
        m.waypoints.pop(0)
        c.head_for(m.waypoints[0])
    involved_done = all(held[a, j] for a, j in INVOLVED)
    others = np.ones(SHAPE, dtype=bool)
    for a, j in INVOLVED:
        others[a, j] = False
    finished = len(m.waypoints) == 1 and ref.settled(moving)
    if finished or (involved_done and ref.settled(others)):
        _closed(c, now)


def _keep_arms_apart(c: ArmController) -> None:
    """Pause every closing joint whose next step inward would bring the arms closer than
    ``arm_clearance_m``; resume a paused one once that step is clear again (the other arm
    was only passing). A joint still paused when all else has stopped stays there."""
    m = c.motion
    crossing, _ = crossing_joints(
        c.measured(), ~m.on_body, poses.INWARD, c.s.arm_lookahead_deg, c.s.arm_clearance_m
    )
    resumed = False
    for arm, joint in INVOLVED:
        if m.on_body[arm, joint]:
            continue
        if (arm, joint) in crossing and not m.paused[arm, joint]:
            _hold(c, arm, joint, 0.0)
            m.paused[arm, joint] = True
        elif (arm, joint) not in crossing and m.paused[arm, joint]:
            m.paused[arm, joint] = False
            resumed = True
    if resumed and m.waypoints:
        c.head_for(m.waypoints[0])


def _closed(c: ArmController, now: float) -> None:
    ref, measured, m = c.reference(), c.measured(), c.motion
    detail: dict[str, Scalar] = {}
    arm_arm = [joint_label(a, j) for a, j in INVOLVED if m.paused[a, j]]
    for a, j in INVOLVED:
        label = joint_label(a, j)
        detail[f"{label}_stopped"] = bool(m.on_body[a, j] or m.paused[a, j])
        detail[f"{label}_deg"] = m.stop_detail.get(f"{label}_deg", round(float(measured[a, j]), 2))
        if f"{label}_nm" in m.stop_detail:
            detail[f"{label}_nm"] = m.stop_detail[f"{label}_nm"]
    detail["height_m"] = c.hug.height_m
    detail["left_lift_deg"] = round(float(ref.target[0, 0]), 2)
    detail["right_lift_deg"] = round(float(ref.target[1, 0]), 2)
    detail["duration_s"] = round(now - c.hug.closing_since_s, 3)
    detail["reason"] = ARM_ARM if arm_arm else "contact"
    detail["arm_arm"] = ",".join(arm_arm)
    detail["arm_clearance_mm"] = round(clearance_m(measured) * 1000.0, 1)
    m.waypoints = []
    ref.reset(ref.target.copy())
    c.enter(ArmPhase.EMBRACED)
    c.emit("closed", c.hug.embrace_id, **detail)
