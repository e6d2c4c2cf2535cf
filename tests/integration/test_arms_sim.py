"""The real controller on the MuJoCo arms and torso, in-process and in lockstep at 100 Hz."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.arms import poses
from services.arms.limits import ELBOW, INVOLVED, LIFT, SHOULDER
from services.arms.settings import ArmsSettings
from sim.arms.torso import Torso
from tests.helpers.arms_rig import sim_rig, world_of
from tests.helpers.fake_arms import Rig

pytestmark = pytest.mark.unit

S = ArmsSettings()
BAND_NM = (0.5, 0.75 * S.release_nm)
"""A closed embrace presses on the person (above 0.5 Nm on each involved joint) and stays well
below the lean-back threshold, so holding never reads as leaning back."""
MAX_DEPTH_M = 0.05
"""Padded arms sink a few centimetres into a clothed person; deeper is passing through."""


def embraced(girth: float, height: float, settings: ArmsSettings = S) -> Rig:
    rig = sim_rig(Torso(girth, height), settings)
    rig.embrace(height_m=height)
    return rig


def mean_torques(rig: Rig, seconds: float) -> np.ndarray:
    start = len(rig.log)
    rig.run(seconds)
    return np.mean([np.abs(entry[4]) for entry in rig.log[start:]], axis=0)


def max_depth(rig: Rig, seconds: float) -> float:
    deepest = 0.0
    for _ in range(round(seconds / 0.01)):
        rig.step()
        deepest = max([deepest, *(t.depth_m for t in world_of(rig).touches())])
    return deepest


@pytest.mark.parametrize(
    ("girth", "height"),
    [
        (0.7, 1.40),
        (1.0, 1.66),
        (1.3, 1.93),
        (1.0, 2.00),
        (1.3, 1.40),
        (0.7, 1.93),
        (0.6, 1.66),
        (0.6, 1.93),
    ],
)
def test_arms_close_on_every_torso_and_every_joint_stops_on_contact(
    girth: float, height: float
) -> None:
    rig = sim_rig(Torso(girth, height))
    rig.send("invite", "i")
    rig.run_until("invite_reached", 15)
    start = len(rig.log)
    rig.send("embrace", "e", height_m=height)
    closed = rig.run_until("closed", 15)
    assert "released" not in rig.kinds()
    for side in ("left", "right"):
        for joint in ("shoulder", "elbow"):
            assert closed.detail[f"{side}_{joint}_stopped"] is True, closed.detail
    # each stop came from contact, before the goal "smaller than any person"
    goal = poses.embrace_waypoints(height, S)[-1]
    angles = rig.log[-1][1]
    assert all(((goal - angles) * poses.INWARD)[a, j] > 5.0 for a, j in INVOLVED)
    peak = max(np.abs(entry[4]).max() for entry in rig.log[start:])
    assert peak < S.release_nm
    # Eq. 2 at this height, the right arm 20° higher, the two further apart by the pass offset
    left, right = poses.lifts(height, S)
    assert angles[0, LIFT] == pytest.approx(left, abs=1.0)
    assert angles[1, LIFT] == pytest.approx(right, abs=1.0)
    held = mean_torques(rig, 1.0)
    for a, j in INVOLVED:
        assert BAND_NM[0] <= held[a, j] <= BAND_NM[1], (a, j, held)
    touching = {t.geom.split("_")[0] for t in world_of(rig).touches()}
    assert touching == {"left", "right"}
    assert max_depth(rig, 0.5) < MAX_DEPTH_M
    assert closed.detail["reason"] == "contact" and closed.detail["arm_arm"] == ""


def test_a_slim_short_person_is_held_by_the_left_arm_the_right_held_short_of_it() -> None:
    """0.6 m girth at 1.40 m: the right hand reaches the left arm before the right arm presses
    on the back. The right arm is held 5 mm short of the left (the clearance rule), ``closed``
    says so, the left arm holds the person in the band, nothing passes through."""
    rig = sim_rig(Torso(0.6, 1.40))
    rig.send("invite", "i")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e", height_m=1.40)
    closed = rig.run_until("closed", 15)
    assert "released" not in rig.kinds()
    assert closed.detail["reason"] == "arm_arm"
    assert closed.detail["arm_arm"] == "right_shoulder,right_elbow"
    assert "right_shoulder_nm" not in closed.detail and "right_elbow_nm" not in closed.detail
    assert "left_shoulder_nm" in closed.detail and "left_elbow_nm" in closed.detail
    assert float(closed.detail["arm_clearance_mm"]) >= 1000 * S.arm_clearance_m
    held = mean_torques(rig, 1.0)
    for joint in (SHOULDER, ELBOW):
        assert BAND_NM[0] <= held[0, joint] <= BAND_NM[1], held
        assert held[1, joint] < BAND_NM[1], held
    assert world_of(rig).arm_overlap()[0] < 0.0
    assert "left" in {t.geom.split("_")[0] for t in world_of(rig).touches()}


def test_gestures_on_the_simulated_arms_match_the_paper() -> None:
    rig = embraced(1.0, 1.66)
    rig.run(0.5)
    expected = {
        "rub": [((0, LIFT), 3.0)],
        "pat": [((0, ELBOW), 3.0), ((0, ELBOW), -3.0)],
        "squeeze": [((a, j), v) for a in (0, 1) for j, v in ((SHOULDER, 1.0), (ELBOW, 3.0))],
    }
    for name, checks in expected.items():
        base = rig.log[-1][1].copy()
        start = len(rig.log)
        rig.send("gesture", name, gesture=name)
        done = rig.run_until("gesture_finished", 4)
        assert done.detail["duration_s"] == pytest.approx(S.gesture_s, abs=0.05)
        rig.run(0.5)
        moved = np.array([entry[1] for entry in rig.log[start:]]) - base
        for (arm, joint), value in checks:
            track = moved[:, arm, joint] * (poses.INWARD[arm, joint] if name == "squeeze" else 1)
            reached = track.max() if value > 0 else track.min()
            assert reached == pytest.approx(value, abs=0.35), (name, arm, joint, reached)
        # the motion itself lasts about the gesture's time, and comes back
        busy = np.nonzero(np.abs(moved[:, :, :3]).max(axis=(1, 2)) > 0.3)[0]
        assert (busy[-1] - busy[0]) * 0.01 == pytest.approx(S.gesture_s, abs=0.35)
        assert np.abs(moved[-1, :, :3]).max() < 0.4
        assert rig.phase() == "embraced"


def test_the_held_squeeze_holds_on_the_simulated_arms_until_stopped() -> None:
    rig = embraced(1.0, 1.66)
    base = rig.log[-1][1].copy()
    rig.send("squeeze_start", "s")
    rig.run(1.0)
    for _ in range(3):
        rig.run(1.5)
        inward = (rig.log[-1][1] - base) * poses.INWARD
        assert inward[:, ELBOW] == pytest.approx([3.0, 3.0], abs=0.35)
        assert rig.phase() == "squeezing"
    rig.send("squeeze_stop", "s2")
    done = rig.run_until("gesture_finished", 2)
    assert done.detail["duration_s"] > 5.0
    rig.run(0.5)
    assert np.abs(rig.log[-1][1] - base)[:, :3].max() < 0.4


def lean_until_released(rig: Rig, ramp_n_per_s: float = 200.0) -> tuple[float, list[float]]:
    """Lean back harder and harder; the force (N) at the release and the torque readings."""
    world = world_of(rig)
    start = len(rig.log)
    for step in range(800):
        force = min(ramp_n_per_s * 0.01 * step, 400.0)
        world.lean(force)
        rig.step()
        if "released" in rig.kinds():
            return force, [np.abs(entry[4]).max() for entry in rig.log[start:]]
    raise AssertionError("the lean-back never released")


@pytest.mark.parametrize("gesture", [None, "held squeeze"])
def test_leaning_back_releases_on_the_first_reading_over_the_threshold(
    gesture: str | None,
) -> None:
    rig = embraced(1.0, 1.66)
    if gesture:
        rig.send("squeeze_start", "s")
        rig.run(1.5)
    _, readings = lean_until_released(rig)
    released = next(e for e in rig.events if e.kind == "released")
    assert released.detail["reason"] == "torque"
    limit = float(str(released.detail["threshold_nm"]))
    assert (limit == S.release_nm) if gesture is None else (S.release_nm < limit < 40.0)
    first_over = next(i for i, r in enumerate(readings) if r > limit)
    assert first_over == len(readings) - 1  # released in the period of the first reading over
    world = world_of(rig)
    angles_then = rig.log[-1][1].copy()
    rig.run(1.0)
    opened = (angles_then - rig.log[-1][1]) * poses.INWARD
    assert (opened[:, [SHOULDER, ELBOW]] > 5.0).all()
    world.lean(0.0)
    rig.run_until("at_rest", 20)
    assert world.touches() == []


def test_a_held_squeeze_needs_no_more_lean_back_than_a_plain_hug() -> None:
    """The paper's 40 Nm held for a whole squeeze needed 2-3x the force; now the same."""
    plain, _ = lean_until_released(embraced(1.0, 1.66))
    squeezing = embraced(1.0, 1.66)
    squeezing.send("squeeze_start", "s")
    squeezing.run(3.0)
    held, _ = lean_until_released(squeezing)
    assert held <= plain * 1.15 + 5.0, (held, plain)


LEAN_LIMIT_N = 150.0
"""The issue's bound on the lean that releases, in every phase."""


@pytest.mark.parametrize("gesture", ["rub", "pat", "squeeze"])
@pytest.mark.parametrize(("girth", "height"), [(0.7, 1.45), (1.3, 1.95)])
def test_a_lean_back_during_a_gesture_releases_as_a_plain_hug_does_and_a_gesture_alone_never(
    gesture: str, girth: float, height: float
) -> None:
    """The threshold follows the gesture's motion: the robot's own gesture releases nobody,
    and a lean-back begun anywhere in it releases under 150 N (a flat 40 Nm took 240-380 N)."""
    alone = embraced(girth, height)
    alone.send("gesture", "g", gesture=gesture)
    alone.run(S.gesture_s + 0.2)
    assert "released" not in alone.kinds(), f"the robot's own {gesture} released the person"
    for into in (0.1, 0.35, 0.7):
        rig = embraced(girth, height)
        rig.send("gesture", "g", gesture=gesture)
        rig.run(into * S.gesture_s)
        force, _ = lean_until_released(rig)
        assert force <= LEAN_LIMIT_N, (gesture, into, force)


def test_the_watchdog_opens_the_arms_when_behavior_goes_silent() -> None:
    rig = embraced(1.0, 1.66, dataclasses.replace(S, watchdog_s=1.0))
    rig.behavior_alive = False
    released = rig.run_until("released", 2)
    assert released.detail["reason"] == "watchdog"
    rig.run_until("at_rest", 20)
    assert world_of(rig).touches() == []


def test_estop_mid_closing_frees_the_person_at_once_and_only_a_reset_rearms() -> None:
    rig = sim_rig(Torso(1.0, 1.66))
    rig.send("invite", "i")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e", height_m=1.66)
    rig.run_until("closed", 30)
    assert world_of(rig).touches()
    got = rig.send("estop", "x")
    assert [e.kind for e in got] == ["accepted", "released", "stopped"]
    assert got[1].detail["reason"] == "estop"
    free = None
    for step in range(150):  # 1.5 s, the promise
        rig.step()
        if not world_of(rig).touches():
            free = step
            break
    assert free is not None, "still touching the person 1.5 s after the e-stop"
    rig.run(4.5)  # open all the way at the release's speed, then stand still
    assert rig.phase() == "stopped" and poses.is_open(world_of(rig).joint_state().angles_deg)
    for kind in ("gesture", "rest", "invite"):
        assert rig.send(kind, kind, gesture="rub")[0].kind == "refused", kind
    assert rig.send("reset", "z")[-1].kind == "reset"
    rig.run_until("at_rest", 20)
