"""The simulated driver's own fail-safe: no command, and it opens raised arms by itself."""

from __future__ import annotations

import numpy as np
import pytest

from services.arms import poses
from services.arms.settings import ArmsSettings
from sim.arms.failsafe import HOLD_AFTER_S, OPEN_AFTER_S, OPEN_DPS, driver_velocity
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld

pytestmark = pytest.mark.unit

CLOSED = poses.HUG_REQUEST.copy()
CLOSED[:, 1:3] += 30.0 * poses.INWARD[:, 1:3]


def test_commands_rule_while_they_come_then_hold_then_open() -> None:
    command = np.full(6, 5.0)
    for arm in (0, 1):
        assert driver_velocity(arm, command, 0.01, CLOSED[arm])[1] == "command"
        held, mode = driver_velocity(arm, command, HOLD_AFTER_S + 0.01, CLOSED[arm])
        assert mode == "hold" and not held.any()
        opening, mode = driver_velocity(arm, None, OPEN_AFTER_S + 0.01, CLOSED[arm])
        assert mode == "open"
        outward = -opening[1:3] * poses.INWARD[arm, 1:3]
        assert (outward > 0).all() and (np.abs(opening) <= OPEN_DPS).all()


def test_the_driver_contract_opens_a_held_person_within_0_3_s_of_silence() -> None:
    """docs/arms.md's driver contract: no command for 0.3 s and a raised arm opens; the
    bound is the contract's own number, not the module's constant."""
    assert OPEN_AFTER_S <= 0.3
    for arm in (0, 1):
        _, before = driver_velocity(arm, None, 0.05, CLOSED[arm])
        assert before != "open"
        _, mode = driver_velocity(arm, None, 0.31, CLOSED[arm])
        assert mode == "open"


def test_arms_at_rest_or_open_do_not_move() -> None:
    for arm in (0, 1):
        for pose in (poses.REST, poses.HUG_REQUEST):
            velocity, mode = driver_velocity(arm, None, 10.0, pose[arm])
            assert mode == "hold" and not velocity.any()


def test_a_silent_driver_lets_a_held_person_go_in_the_physics() -> None:
    """A closed embrace, no controller: the simulated driver alone frees the torso. The arms
    start from the embrace's own pose (the right arm 20° higher, Eq. 2): from the level hug
    request pose the two arms, which collide, would meet each other before the torso."""
    world = ArmsWorld(Torso(1.0, 1.70))
    start = poses.embrace_waypoints(1.70, ArmsSettings())[0]
    world.set_angles(start)
    for _ in range(400):  # close on the torso at 20°/s, as the controller would
        angles = world.joint_state().angles_deg
        for i, arm in enumerate(("left", "right")):
            v = np.zeros(6)
            v[1:3] = 20.0 * poses.INWARD[i, 1:3]
            world.command(arm, v)
        world.step()
        if len(world.touches()) >= 4:
            break
    assert world.touches(), "the arms never reached the torso"
    for step in range(300):
        angles = world.joint_state().angles_deg
        for i, arm in enumerate(("left", "right")):
            world.command(arm, driver_velocity(i, None, OPEN_AFTER_S + 0.01 * step, angles[i])[0])
        world.step()
        if not world.touches():
            break
    assert not world.touches(), "still held after 3 s of the driver's own opening"
    assert step * 0.01 < 1.5
