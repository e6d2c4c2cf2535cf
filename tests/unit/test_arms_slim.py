"""Arm-arm contact: around a slim person the hands must not pass through the other arm."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.arms import clearance, poses
from services.arms.closing import ARM_ARM
from services.arms.settings import ArmsSettings
from sim.arms import model
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld
from tests.helpers.arms_rig import sim_rig, world_of

S = ArmsSettings()
MAX_OVERLAP_M = 0.003
"""A few millimetres: the stiff arm-arm contact, nothing passing through."""


def close_on(girth: float, settings: ArmsSettings = S, height: float = 1.66) -> tuple:
    """Invite and embrace; the ``closed`` event (or None), the deepest arm-arm overlap while
    closing, the events and the held torques of the involved joints."""
    rig = sim_rig(Torso(girth, height), settings)
    rig.send("invite", "i")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e", height_m=height)
    deepest = -1.0
    for _ in range(1500):
        rig.step()
        deepest = max(deepest, world_of(rig).arm_overlap()[0])
        if "closed" in rig.kinds() or "released" in rig.kinds():
            break
    closed = next((e for e in rig.events if e.kind == "closed"), None)
    rig.run(0.5)
    held = np.mean([np.abs(entry[4]) for entry in rig.log[-50:]], axis=0)[:, 1:3]
    return closed, deepest, rig.kinds(), held


def test_the_controller_and_the_simulator_see_the_same_arms() -> None:
    assert clearance.PADDED_RADIUS_M == model.LINK_RADIUS_M
    world = ArmsWorld(None, noise_nm=0.0)
    for left in ((170, 245, 160, 0, 0, 0), (150, 290, 70, 0, 0, 0), (160, 300, 50, 0, 0, 0)):
        angles = poses.mirrored(left)
        angles[1, 0] = (angles[1, 0] - 25.0) % 360.0
        world.set_angles(angles)
        assert clearance.clearance_m(angles) == pytest.approx(-world.arm_overlap()[0], abs=0.002)


def test_a_closing_joint_that_would_push_into_the_other_arm_is_held() -> None:
    angles = poses.mirrored((150, 300, 50, 0, 0, 0))
    assert clearance.clearance_m(angles) < 0
    moving = np.ones((2, 6), dtype=bool)
    crossing, now = clearance.crossing_joints(angles, moving, poses.INWARD, 1.5, 0.005)
    assert now < 0 and crossing
    apart, wide = clearance.crossing_joints(poses.HUG_REQUEST, moving, poses.INWARD, 1.5, 0.005)
    assert apart == [] and wide > 0.1


def test_a_slim_person_is_held_without_the_hands_passing_through_the_other_arm() -> None:
    closed, deepest, kinds, held = close_on(0.6)
    assert "released" not in kinds
    assert closed is not None and closed.detail["reason"] == ARM_ARM
    assert closed.detail["arm_arm"]
    assert deepest < MAX_OVERLAP_M, deepest
    assert held.max() < S.release_nm


def test_without_the_clearance_rule_the_slim_hug_goes_wrong() -> None:
    """The rule's own check: switched off, the arms jam into each other and let go (the
    lift's torque reads as a lean-back) or overlap."""
    closed, deepest, kinds, _ = close_on(0.6, dataclasses.replace(S, arm_clearance_m=0.0))
    assert closed is None or deepest >= MAX_OVERLAP_M or "released" in kinds


@pytest.mark.parametrize("girth", [0.8, 1.0, 1.2])
def test_a_normal_girth_closes_on_contact_as_before(girth: float) -> None:
    closed, deepest, kinds, held = close_on(girth)
    assert "released" not in kinds
    assert closed is not None and closed.detail["reason"] == "contact"
    assert closed.detail["arm_arm"] == ""
    assert deepest < 0.0
    assert (held > 0.5).all(), held
