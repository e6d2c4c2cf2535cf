"""Arm-arm contact: around a slim person the hands must not pass through the other arm."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.arms import clearance, poses
from services.arms.closing import ARM_ARM
from services.arms.interface import Event
from services.arms.settings import ArmsSettings
from sim.arms import model
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld
from tests.helpers.arms_rig import sim_rig, world_of

pytestmark = pytest.mark.unit

S = ArmsSettings()
MAX_OVERLAP_M = 0.003
"""A few millimetres: the stiff arm-arm contact, nothing passing through."""


@dataclasses.dataclass
class Closing:
    closed: Event | None
    deepest_m: float
    """The deepest arm-arm overlap while closing (negative: the narrowest gap)."""
    kinds: list[str]
    held_nm: np.ndarray
    """The involved joints' mean torques half a second after closing (arm x shoulder/elbow)."""
    on_torso: set[str]
    """The arms touching the torso then."""


def close_on(girth: float, settings: ArmsSettings = S, height: float = 1.66) -> Closing:
    """Invite and embrace a simulated person; what the closing did."""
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
    on_torso = {t.geom.split("_")[0] for t in world_of(rig).touches()}
    return Closing(closed, deepest, rig.kinds(), held, on_torso)


def test_the_controller_and_the_simulator_see_the_same_arms() -> None:
    assert clearance.PADDED_RADIUS_M == model.LINK_RADIUS_M
    world = ArmsWorld(None, noise_nm=0.0)
    for left in ((170, 245, 160, 0, 0, 0), (150, 290, 70, 0, 0, 0), (160, 300, 50, 0, 0, 0)):
        angles = poses.mirrored(left)
        angles[1, 0] = (angles[1, 0] - 25.0) % 360.0
        world.set_angles(angles)
        assert clearance.clearance_m(angles) == pytest.approx(-world.arm_overlap()[0], abs=0.002)


@pytest.mark.parametrize("arm_contact", [True, False])
def test_the_simulated_arms_collide_instead_of_passing_through(arm_contact: bool) -> None:
    """Driven inward past each other for 6 s with nobody there, the two arms stall on each
    other within a few millimetres; ``arm_contact=False`` is the old pass-through (kept to
    measure what it hid), where the arms sink centimetres into each other."""
    world = ArmsWorld(None, noise_nm=0.0, arm_contact=arm_contact)
    world.set_angles(poses.embrace_waypoints(1.66, S)[0])
    deepest = -1.0
    for _ in range(600):
        for i, arm in enumerate(("left", "right")):
            velocity = np.zeros(6)
            velocity[1:3] = 20.0 * poses.INWARD[i, 1:3]
            world.command(arm, velocity)
        world.step()
        deepest = max(deepest, world.arm_overlap()[0])
    assert (deepest < MAX_OVERLAP_M) is arm_contact, deepest


def test_a_closing_joint_that_would_push_into_the_other_arm_is_held() -> None:
    angles = poses.mirrored((150, 300, 50, 0, 0, 0))
    assert clearance.clearance_m(angles) < 0
    moving = np.ones((2, 6), dtype=bool)
    crossing, now = clearance.crossing_joints(angles, moving, poses.INWARD, 1.5, 0.005)
    assert now < 0 and crossing
    apart, wide = clearance.crossing_joints(poses.HUG_REQUEST, moving, poses.INWARD, 1.5, 0.005)
    assert apart == [] and wide > 0.1


def test_a_slim_short_person_is_held_without_the_hands_passing_through_the_other_arm() -> None:
    """0.6 m girth at 1.40 m: the right hand reaches the left arm (which there lies under it)
    before the right arm presses on the back; the right arm stops 5 mm short of it, ``closed``
    says which joints stopped on the other arm; the left arm holds the person."""
    got = close_on(0.6, height=1.40)
    assert "released" not in got.kinds
    assert got.closed is not None and got.closed.detail["reason"] == ARM_ARM
    assert got.closed.detail["arm_arm"] == "right_shoulder,right_elbow"
    assert float(got.closed.detail["arm_clearance_mm"]) >= 1000 * S.arm_clearance_m
    assert got.deepest_m < MAX_OVERLAP_M, got.deepest_m
    assert got.held_nm.max() < S.release_nm
    assert (got.held_nm[0] > 0.5).all(), got.held_nm


PAPER_POSE = dataclasses.replace(S, arm_pass_offset_deg=0.0)


def test_without_the_clearance_rule_the_hands_jam_and_let_go() -> None:
    """The rule's own check, in the paper's pose where the left hand meets the right forearm
    on a slim person: switched off, the arms push into each other and let go (the lift's
    torque reads as a lean-back) or overlap; switched on, the embrace closes on the other arm
    and holds."""
    off = close_on(0.6, dataclasses.replace(PAPER_POSE, arm_clearance_m=0.0))
    assert off.closed is None or off.deepest_m >= MAX_OVERLAP_M or "released" in off.kinds
    on = close_on(0.6, PAPER_POSE)
    assert "released" not in on.kinds
    assert on.closed is not None and on.closed.detail["reason"] == ARM_ARM
    assert on.deepest_m < MAX_OVERLAP_M


def test_with_the_papers_pose_the_left_hand_meets_the_right_forearm() -> None:
    """The pass offset's reason: with the paper's 20° alone, the left arm is held on the right
    forearm before it presses on a 1.0 m torso."""
    got = close_on(1.0, PAPER_POSE)
    assert "released" not in got.kinds
    assert got.closed is not None and got.closed.detail["reason"] == ARM_ARM
    assert got.closed.detail["arm_arm"] == "left_shoulder,left_elbow"
    assert (got.held_nm[0] < 0.5).all(), got.held_nm


@pytest.mark.parametrize(
    ("girth", "height"), [(0.6, 1.66), (0.6, 1.93), (0.8, 1.66), (1.0, 1.40), (1.2, 2.00)]
)
def test_other_torsos_close_on_contact_with_both_arms_pressing(girth: float, height: float) -> None:
    got = close_on(girth, height=height)
    assert "released" not in got.kinds
    assert got.closed is not None and got.closed.detail["reason"] == "contact"
    assert got.closed.detail["arm_arm"] == ""
    assert got.deepest_m < 0.0
    assert (got.held_nm > 0.5).all(), got.held_nm
    assert got.on_torso == {"left", "right"}
