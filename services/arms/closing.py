"""Closing on a body: each involved joint stops where its torque says it met the person, and
the embrace is closed once all four have stopped (or the goal is reached with nobody there)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.fields import Scalar
from common.messages import ArmPhase
from services.arms import poses
from services.arms.limits import INVOLVED, SHAPE, joint_label
from services.arms.motion import BLEND_DEG

if TYPE_CHECKING:
    from services.arms.core import ArmController


def step(c: ArmController, now: float) -> None:
    """One control period of closing: stop the joints that met the body, move on."""
    ref, measured, m = c.reference(), c.measured(), c.motion
    for arm, joint, mean in c.contact.update(c.feedback.torques, c.feedback.new_readings):
        if m.on_body[arm, joint]:
            continue
        m.on_body[arm, joint] = True
        at = measured[arm, joint]
        target = at + c.s.final_offset_deg * poses.INWARD[arm, joint]
        mask = np.zeros(SHAPE, dtype=bool)
        mask[arm, joint] = True
        hold = ref.p.copy()
        hold[arm, joint] = target
        ref.reset(hold, mask)
        label = joint_label(arm, joint)
        m.stop_detail[f"{label}_deg"] = round(float(at), 2)
        m.stop_detail[f"{label}_nm"] = round(mean, 2)
        m.stop_detail[f"{label}_stopped"] = True
    moving = ~m.on_body
    if len(m.waypoints) > 1 and ref.near(BLEND_DEG, moving):
        m.waypoints.pop(0)
        c.head_for(m.waypoints[0])
    involved_done = all(m.on_body[a, j] for a, j in INVOLVED)
    others = np.ones(SHAPE, dtype=bool)
    for a, j in INVOLVED:
        others[a, j] = False
    finished = len(m.waypoints) == 1 and ref.settled(moving)
    if finished or (involved_done and ref.settled(others)):
        _closed(c, now)


def _closed(c: ArmController, now: float) -> None:
    ref, measured, m = c.reference(), c.measured(), c.motion
    detail: dict[str, Scalar] = {}
    for a, j in INVOLVED:
        label = joint_label(a, j)
        detail[f"{label}_stopped"] = bool(m.on_body[a, j])
        detail[f"{label}_deg"] = m.stop_detail.get(f"{label}_deg", round(float(measured[a, j]), 2))
        if f"{label}_nm" in m.stop_detail:
            detail[f"{label}_nm"] = m.stop_detail[f"{label}_nm"]
    detail["height_m"] = c.hug.height_m
    detail["left_lift_deg"] = round(float(ref.target[0, 0]), 2)
    detail["right_lift_deg"] = round(float(ref.target[1, 0]), 2)
    detail["duration_s"] = round(now - c.hug.closing_since_s, 3)
    m.waypoints = []
    ref.reset(ref.target.copy())
    c.enter(ArmPhase.EMBRACED)
    c.emit("closed", c.hug.embrace_id, **detail)
