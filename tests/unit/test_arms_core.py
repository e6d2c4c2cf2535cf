"""The hug controller on kinematic fake arms, a fake clock and scripted torques.

Long on purpose: one controller, every phase and its way back to rest, on one fake rig;
tests/unit/test_safety_rules_are_tested.py names the tests here that guard each arms rule.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any
from unittest import mock

import numpy as np
import pytest

from common.messages import ARM_PHASES, ArmCommandKind, ArmPhase
from services.arms import commands, phases, poses
from services.arms.core import Command, Feedback
from services.arms.limits import ELBOW, INVOLVED, LIFT, SHOULDER
from services.arms.settings import ArmsSettings
from tests.helpers.fake_arms import FakeArms, Rig

pytestmark = pytest.mark.unit

S = ArmsSettings()


def torque_on(arm: int, joint: int, value: float) -> np.ndarray:
    out = np.zeros((2, 6))
    out[arm, joint] = value
    return out


def turning_points(x: np.ndarray, swing: float = 0.5) -> list[float]:
    """The extremes of a signal, ignoring wiggles smaller than ``swing``."""
    turns: list[float] = []
    extreme, direction = float(x[0]), 0.0
    for value in map(float, x[1:]):
        if direction == 0:
            if abs(value - float(x[0])) > swing:
                direction, extreme = float(np.sign(value - float(x[0]))), value
        elif (value - extreme) * direction > 0:
            extreme = value
        elif abs(value - extreme) > swing:
            turns.append(extreme)
            direction, extreme = -direction, value
    return turns


def fake(rig: Rig) -> FakeArms:
    assert isinstance(rig.arms, FakeArms)
    return rig.arms


def embraced_rig(**settings: float) -> Rig:
    rig = Rig(settings=dataclasses.replace(S, **settings))
    rig.embrace(contact=20.0)
    rig.run(0.5)
    return rig


def test_parked_arms_start_at_rest_and_elsewhere_open_then_rest() -> None:
    """A controller (re)started with the arms away from rest may find someone in them: it
    opens them and goes to rest by itself, and refuses a new invitation until it is there."""
    assert Rig().phase() == "rest"
    closed = poses.HUG_REQUEST.copy()
    closed[:, [SHOULDER, ELBOW]] += 25.0 * poses.INWARD[:, [SHOULDER, ELBOW]]
    elsewhere = Rig(arms=FakeArms(angles=closed))
    assert elsewhere.phase() == "releasing"
    released = [e for e in elsewhere.events if e.kind == "released"]
    assert released and released[0].detail["reason"] == "startup"
    assert elsewhere.send("invite")[0].kind == "refused"
    before = fake(elsewhere).angles.copy()
    elsewhere.run(0.5)
    outward = (before - fake(elsewhere).angles) * poses.INWARD
    assert (outward[:, [SHOULDER, ELBOW]] > 2.0).all()
    elsewhere.run_until("at_rest", 20)
    assert elsewhere.send("invite")[0].kind == "accepted"


def test_invite_lifts_the_arms_to_the_hug_request_pose() -> None:
    rig = Rig()
    assert [e.kind for e in rig.send("invite", "i1")] == ["accepted"]
    event = rig.run_until("invite_reached", 15)
    assert event.command_id == "i1"
    assert np.abs(fake(rig).angles - poses.HUG_REQUEST).max() < 0.2
    assert rig.phase() == "inviting"


def test_each_involved_joint_stops_where_its_3_reading_mean_passes_its_threshold() -> None:
    rig = Rig()
    contacts = {(0, SHOULDER): 25.0, (0, ELBOW): 30.0, (1, SHOULDER): 15.0, (1, ELBOW): 40.0}
    fake(rig).contact_inward_deg = contacts
    rig.send("invite")
    rig.run_until("invite_reached", 15)
    start = len(rig.log)
    rig.send("embrace", "e1", height_m=1.66)
    closed = rig.run_until("closed", 30)
    assert closed.command_id == "e1" and rig.phase() == "embraced"
    stiffness = fake(rig).stiffness
    for (arm, joint), at in contacts.items():
        label = f"{('left', 'right')[arm]}_{'shoulder' if joint == SHOULDER else 'elbow'}"
        assert closed.detail[f"{label}_stopped"] is True
        # replay the torques the controller saw: the stop is the first step whose mean passed
        angles = np.array([entry[1][arm, joint] for entry in rig.log[start:]])
        inward = (angles - poses.HUG_REQUEST[arm, joint]) * poses.INWARD[arm, joint]
        torque = stiffness * np.maximum(0.0, inward - at)
        mean = np.convolve(torque, np.ones(3) / 3, mode="full")[: len(torque)]
        first = int(np.argmax(mean > S.stop_shoulder_nm))
        assert closed.detail[f"{label}_deg"] == pytest.approx(angles[first], abs=0.01)
        assert closed.detail[f"{label}_nm"] == pytest.approx(mean[first], abs=0.01)
        assert abs(fake(rig).angles[arm, joint] - angles[first]) < 0.3  # and stays there
    rig.run(2.0)
    held = fake(rig).torques()
    assert all(abs(held[a, j]) < S.release_nm for a, j in INVOLVED)


def test_a_single_spike_does_not_stop_a_joint() -> None:
    rig = Rig()
    fake(rig).contact_inward_deg = {j: 30.0 for j in INVOLVED}
    rig.send("invite")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e1", height_m=1.66)
    rig.run(1.5)
    spike_at = fake(rig).t
    spike = 15.0  # over the 6 Nm threshold, but its 3-reading mean is not
    fake(rig).extra = lambda t: torque_on(0, ELBOW, spike if abs(t - spike_at) < 0.005 else 0.0)
    rig.run(0.1)
    assert not rig.core.motion.on_body.any()
    closed = rig.run_until("closed", 30)
    assert closed.detail["left_elbow_nm"] < 15.0


def test_without_a_body_the_arms_close_until_they_would_meet_each_other() -> None:
    """Nobody there: the goal (smaller than any person) lies past the point where the hands
    reach the other arm, so the arms cannot honestly reach it; the clearance rule holds the
    joints that would push one arm into the other, and ``closed`` says so (no joint stopped on
    a body, no torque stop, the arms still apart)."""
    rig = Rig()
    rig.send("invite")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e1", height_m=1.66)
    closed = rig.run_until("closed", 40)
    assert closed.detail["reason"] == "arm_arm" and closed.detail["arm_arm"]
    assert not any(key.endswith("_nm") for key in closed.detail)
    assert float(closed.detail["arm_clearance_mm"]) >= 1000 * S.arm_clearance_m
    goal = poses.embrace_waypoints(1.66, S)[-1]
    short = ((goal - fake(rig).angles) * poses.INWARD)[:, [SHOULDER, ELBOW]]
    assert short.max() > 5.0


def test_without_the_clearance_rule_nobody_there_means_the_goal() -> None:
    """The fake arms do not collide: with the rule off the arms reach the goal, nothing stops."""
    rig = Rig(settings=dataclasses.replace(S, arm_clearance_m=0.0))
    rig.send("invite")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e1", height_m=1.66)
    closed = rig.run_until("closed", 40)
    assert closed.detail["reason"] == "contact" and closed.detail["arm_arm"] == ""
    assert not any(
        closed.detail[f"{side}_{j}_stopped"]
        for side in ("left", "right")
        for j in ("shoulder", "elbow")
    )
    goal = poses.embrace_waypoints(1.66, S)[-1]
    assert np.abs(fake(rig).angles - goal).max() < 0.3


@pytest.mark.parametrize("height", [1.40, 1.66, 1.93, 2.00, None])
def test_the_user_height_sets_the_shoulder_lift_by_eq2(height: float | None) -> None:
    """Eq. 2 and the right arm's 20° (test_arms_height), the arms further apart by the pass
    offset so the hands pass each other."""
    rig = Rig()
    closed = rig.embrace(contact=20.0, height_m=height)
    left, right = poses.lifts(height if height is not None else S.default_height_m, S)
    assert fake(rig).angles[0, LIFT] == pytest.approx(left, abs=0.2)
    assert fake(rig).angles[1, LIFT] == pytest.approx(right, abs=0.2)
    assert (360 - fake(rig).angles[1, LIFT]) - fake(rig).angles[0, LIFT] == pytest.approx(
        20 + S.arm_pass_offset_deg, abs=0.3
    )
    assert closed.detail["left_lift_deg"] == pytest.approx(left, abs=0.01)
    accepted = [e for e in rig.events if e.kind == "accepted" and e.detail["command"] == "embrace"]
    assert accepted[0].detail["defaulted"] is (height is None)


@pytest.mark.parametrize(
    ("name", "joint", "peaks"),
    [("rub", (0, LIFT), [3.0, 0.0, 3.0]), ("pat", (0, ELBOW), [3.0, -3.0, 3.0, -3.0])],
)
def test_rub_and_pat_move_the_left_arm_as_the_paper_says(
    name: str, joint: tuple[int, int], peaks: list[float]
) -> None:
    rig = embraced_rig()
    base = fake(rig).angles.copy()
    start = len(rig.log)
    got = rig.send("gesture", "g1", gesture=name)
    assert [e.kind for e in got] == ["accepted", "gesture_started"]
    assert rig.phase() == "gesture"
    done = rig.run_until("gesture_finished", 5)
    assert done.detail["duration_s"] == pytest.approx(S.gesture_s, abs=0.05)
    assert rig.phase() == "embraced"
    rig.run(0.3)
    trace = np.array([entry[1][joint] for entry in rig.log[start:]]) - base[joint]
    assert turning_points(trace) == pytest.approx(peaks, abs=0.15)
    assert abs(trace[-1]) < 0.1
    others = np.array([entry[1] for entry in rig.log[start:]]) - base
    others[:, joint[0], joint[1]] = 0
    assert np.abs(others).max() < 0.1


def test_the_fixed_squeeze_tightens_all_four_joints_and_lets_go_again() -> None:
    rig = embraced_rig()
    base = fake(rig).angles.copy()
    rig.send("gesture", "g1", gesture="squeeze")
    rig.run(1.0)
    inward = (fake(rig).angles - base) * poses.INWARD
    assert inward[:, SHOULDER] == pytest.approx([1.0, 1.0], abs=0.1)
    assert inward[:, ELBOW] == pytest.approx([3.0, 3.0], abs=0.15)
    done = rig.run_until("gesture_finished", 3)
    assert done.detail["duration_s"] == pytest.approx(S.gesture_s, abs=0.05)
    rig.run(0.3)
    assert np.abs(fake(rig).angles - base).max() < 0.1


def test_the_held_squeeze_lasts_until_squeeze_stop() -> None:
    rig = embraced_rig()
    base = fake(rig).angles.copy()
    started = rig.send("squeeze_start", "s1")
    assert [e.kind for e in started] == ["accepted", "gesture_started"]
    assert started[1].detail["modal"] is True
    for _ in range(4):
        rig.run(2.0)
        assert rig.phase() == "squeezing"
        inward = (fake(rig).angles - base) * poses.INWARD
        assert inward[:, ELBOW] == pytest.approx([3.0, 3.0], abs=0.15)
    assert "gesture_finished" not in rig.kinds()
    assert rig.send("squeeze_start", "s2")[0].kind == "refused"
    rig.send("squeeze_stop", "s3")
    done = rig.run_until("gesture_finished", 2)
    assert done.command_id == "s1" and done.detail["duration_s"] > 8.0
    rig.run(0.3)
    assert rig.phase() == "embraced"
    assert np.abs(fake(rig).angles - base).max() < 0.1


def test_a_rub_layers_on_a_held_squeeze() -> None:
    rig = embraced_rig()
    rig.send("squeeze_start", "s1")
    rig.run(1.0)
    assert [e.kind for e in rig.send("gesture", "g1", gesture="rub")] == [
        "accepted",
        "gesture_started",
    ]
    assert rig.phase() == "gesture"
    assert rig.send("gesture", "g2", gesture="squeeze")[0].kind == "refused"
    rig.run_until("gesture_finished", 3)
    assert rig.phase() == "squeezing"


@pytest.mark.parametrize(
    ("gesturing", "limit"), [(False, S.release_nm), (True, S.release_nm + S.raise_squeeze_nm)]
)
def test_one_reading_above_the_lean_back_threshold_opens_at_once(
    gesturing: bool, limit: float
) -> None:
    rig = embraced_rig()
    if gesturing:  # a squeeze holding tight: the threshold raised by its whole raise
        rig.send("gesture", "g1", gesture="squeeze")
        rig.run(0.4 * S.gesture_s)
    arms = fake(rig)
    arms.contact_inward_deg = {}  # only the scripted lean-back torque from here on
    arms.extra = lambda t: torque_on(1, SHOULDER, -(limit - 0.5))
    rig.run(0.2 * S.gesture_s)
    assert "released" not in rig.kinds()
    before = arms.angles.copy()
    over = len(rig.log)
    arms.extra = lambda t: torque_on(1, SHOULDER, -(limit + 0.5))
    rig.step()
    released = [e for e in rig.events if e.kind == "released"]
    assert released and released[0].detail["reason"] == "torque"
    assert released[0].detail["joint"] == "right_shoulder"
    assert released[0].detail["threshold_nm"] == limit
    assert len(rig.log) == over + 1  # in the very control period that saw the reading
    arms.extra = None
    rig.run(1.0)
    outward = (before - arms.angles) * poses.INWARD
    assert (outward[:, [SHOULDER, ELBOW]] > 2.0).all()
    rig.run_until("at_rest", 20)
    assert np.abs(arms.angles - poses.REST).max() < 0.3


def test_release_command_opens_and_answers_released_command() -> None:
    rig = embraced_rig()
    got = rig.send("release", "r1", reason="contact_off")
    assert [e.kind for e in got] == ["accepted", "released"]
    assert got[1].detail["reason"] == "command"
    rig.run_until("at_rest", 20)
    again = rig.send("release", "r2", reason="contact_off")
    assert again[1].kind == "released" and again[1].detail["holding"] is False
    assert again[2].kind == "at_rest"  # already there: acknowledged at once


def test_watchdog_opens_when_behavior_falls_silent() -> None:
    rig = embraced_rig(watchdog_s=1.0)
    rig.behavior_alive = False
    silent_from = rig.now
    released = rig.run_until("released", 3)
    assert released.detail["reason"] == "watchdog"
    assert rig.now - silent_from == pytest.approx(1.0, abs=0.05)


def test_watchdog_opens_at_once_when_behavior_liveliness_vanishes() -> None:
    rig = embraced_rig()
    rig.behavior_alive = False
    rig.core.behavior_lost()
    rig.step()
    released = [e for e in rig.events if e.kind == "released"]
    assert released and released[0].detail == {"reason": "watchdog", "behavior": "token gone"}


def test_watchdog_leaves_arms_at_rest_alone() -> None:
    rig = Rig(settings=dataclasses.replace(S, watchdog_s=0.5))
    rig.behavior_alive = False
    rig.run(2.0)
    assert rig.kinds() == []


def test_estop_latches_until_an_operators_reset() -> None:
    """An e-stop opens the arms and then refuses every move, rest included, through a fault
    and its recovery, until a reset; only then do the arms go to rest and take commands."""
    rig = Rig()
    fake(rig).contact_inward_deg = {j: 30.0 for j in INVOLVED}
    rig.send("invite")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e1", height_m=1.66)
    rig.run(1.0)
    got = rig.core.command(Command("x1", "estop", {}, sender="console"), rig.now)
    assert [e.kind for e in got] == ["accepted", "released", "stopped"]
    assert got[1].detail["reason"] == "estop" and got[2].detail["by"] == "console"
    assert rig.step().phase == "stopped"
    assert "latched (console)" in str(rig.core.summary()["estop"])
    rig.run(3.0)
    assert poses.is_open(fake(rig).angles) and rig.phase() == "stopped"

    def everything_but_reset_is_refused() -> None:
        for kind in ArmCommandKind:
            if kind in (ArmCommandKind.RELEASE, ArmCommandKind.ESTOP, ArmCommandKind.RESET):
                continue
            params = {"height_m": 1.7} if kind == "embrace" else {"gesture": "rub"}
            answer = rig.send(kind, f"late-{kind}", **params)
            assert answer[0].kind == "refused", kind
            assert "an operator must reset" in str(answer[0].detail["reason"])
        assert [e.kind for e in rig.send("release", "r")] == ["accepted", "released"]
        rig.run(0.5)
        assert rig.phase() == "stopped"

    everything_but_reset_is_refused()
    rig.feedback_ok = False  # a fault under the latch
    rig.run(0.3)
    assert rig.phase() == "fault"
    rig.feedback_ok = True
    rig.run(S.recover_s + 1.0)
    assert rig.phase() == "stopped" and rig.kinds()[-1] == "stopped"
    everything_but_reset_is_refused()

    got = rig.core.operator_command(Command("z1", "reset", {}, sender="operator"), rig.now)
    assert [e.kind for e in got] == ["accepted", "reset"]
    assert got[1].detail == {"by": "operator", "phase": "stopped", "latched": True}
    assert "estop" not in rig.core.summary()
    rig.run_until("at_rest", 30)
    assert rig.send("invite")[0].kind == "accepted"
    again = rig.send("reset", "z2")  # nothing latched: still answered, for behavior's sake
    assert again[-1].kind == "reset" and again[-1].detail["latched"] is False


def test_estop_around_a_person_opens_at_once_as_a_release_does() -> None:
    """The e-stop's way out is the release's own opening, from the first step: no pause, no
    slower speed (a stopped robot must not keep anyone held); then it stays open."""
    opened = {}
    for kind in ("estop", "release"):
        rig = embraced_rig()
        held = fake(rig).angles.copy()
        rig.send(kind, "x")
        rig.run(0.5)
        opened[kind] = ((held - fake(rig).angles) * poses.INWARD)[:, [SHOULDER, ELBOW]]
        assert (opened[kind] > 3.0).all(), kind
        if kind == "estop":
            rig.run(8.0)
            assert poses.is_open(fake(rig).angles) and rig.phase() == "stopped"
            assert rig.send("invite")[0].kind == "refused"
    np.testing.assert_allclose(opened["estop"], opened["release"], atol=0.5)


def test_commands_outside_the_limits_or_out_of_turn_are_refused_with_a_reason() -> None:
    rig = Rig()
    cases = [
        (("gesture",), {"gesture": "rub"}, "not embracing"),
        (("embrace",), {"height_m": "tall"}, "not a number"),
        (("embrace",), {"height_m": 5.0}, "not a person's height"),
        (("squeeze_stop",), {}, "not squeezing"),
    ]
    for (kind,), params, why in cases:
        got = rig.send(kind, **params)
        assert got[0].kind == "refused", (kind, got)
        assert why in str(got[0].detail["reason"]) and got[0].detail["command"] == kind
    rig.embrace(contact=20.0)
    for kind, params, why in [
        ("invite", {}, "holding a person"),
        ("embrace", {"height_m": 1.7}, "holding a person"),
        ("gesture", {"gesture": "hug"}, "unknown gesture"),
    ]:
        got = rig.send(kind, **params)
        assert got[0].kind == "refused" and why in str(got[0].detail["reason"])
    rig.send("gesture", "g1", gesture="pat")
    busy = rig.send("gesture", "g2", gesture="rub")
    assert busy[0].kind == "refused" and "still running" in str(busy[0].detail["reason"])


def test_a_gesture_that_would_pass_a_joint_limit_is_refused() -> None:
    # nobody there, and the fake arms pass through each other: the left elbow closes to its
    # 40° goal (the clearance rule, off here, would hold it short of the other arm)
    rig = Rig(settings=dataclasses.replace(S, arm_clearance_m=0.0))
    rig.embrace(contact=None)
    rig.core.s = dataclasses.replace(rig.core.s, limit_margin_deg=19.0)  # joint 3: 38-322°
    got = rig.send("gesture", "g1", gesture="pat")
    assert got[0].kind == "refused"
    assert "left joint 3 would go to 37.0°, outside 38-322°" in str(got[0].detail["reason"])
    assert rig.send("gesture", "g2", gesture="rub")[0].kind == "accepted"


def test_a_gesture_faster_than_the_jaco_allows_is_refused() -> None:
    rig = embraced_rig(gesture_s=0.2)
    got = rig.send("gesture", "g1", gesture="rub")
    assert got[0].kind == "refused" and "36°/s limit" in str(got[0].detail["reason"])


def test_lost_feedback_while_holding_is_a_silent_fault_that_ends_open() -> None:
    """No feedback: send nothing (the driver opens on its own); feedback back: open, rest."""
    rig = embraced_rig()
    rig.feedback_ok = False
    rig.run(0.5)
    faults = [e for e in rig.events if e.kind == "fault"]
    assert len(faults) == 1 and "no joint feedback" in str(faults[0].detail["reason"])
    out = rig.step()
    assert out.phase == "fault" and not out.send and not out.velocities_dps.any()
    assert rig.send("invite")[0].kind == "refused"
    release = rig.send("release", "r1")
    assert [e.kind for e in release] == ["accepted", "released"]
    rig.feedback_ok = True
    before = fake(rig).angles.copy()
    rig.run(S.recover_s - 0.05)
    assert rig.phase() == "fault" and np.abs(fake(rig).angles - before).max() == 0
    opened = rig.run_until("released", 0.2)
    assert opened.detail["reason"] == "recovered"
    rig.run(0.5)
    outward = (before - fake(rig).angles) * poses.INWARD
    assert (outward[:, [SHOULDER, ELBOW]] > 2.0).all()
    rig.run_until("at_rest", 30)
    assert rig.send("invite")[0].kind == "accepted"


def _in_phase(phase: str) -> Rig:
    if phase in ("embraced", "gesture", "squeezing", "releasing", "stopped", "fault"):
        rig = embraced_rig()
        if phase == "gesture":
            rig.send("gesture", "g", gesture="pat")
        elif phase == "squeezing":
            rig.send("squeeze_start", "s")
        elif phase == "releasing":
            rig.send("release", "r0")
        elif phase == "stopped":
            rig.send("estop", "x")
        elif phase == "fault":
            rig.feedback_ok = False
        rig.run(0.3)
        return rig
    rig = Rig()
    fake(rig).contact_inward_deg = {j: 20.0 for j in INVOLVED}
    if phase in ("inviting", "closing"):
        rig.send("invite", "i")
        rig.run(0.3)
    if phase == "closing":
        rig.run_until("invite_reached", 20)
        rig.send("embrace", "e", height_m=1.66)
        rig.run(0.5)
    return rig


@pytest.mark.parametrize("phase", [p for p in ARM_PHASES if p != "moving"])
def test_release_is_accepted_and_answered_in_every_phase(phase: str) -> None:
    rig = _in_phase(phase)
    assert rig.phase() == phase
    got = [e.kind for e in rig.send("release", "r") if e.kind != "gesture_finished"]
    assert got == ["accepted", "released"] + (["at_rest"] if phase == "rest" else [])
    rig.feedback_ok = True
    if phase == "stopped":
        rig.run(10.0)
        assert poses.closure_deg(fake(rig).angles) <= 2.5
    elif phase != "rest":
        rig.run_until("at_rest", 40)
    assert np.abs(fake(rig).angles - poses.REST).max() < 0.5 or phase == "stopped"


def test_stale_feedback_from_either_arm_is_a_fault() -> None:
    rig = embraced_rig()
    good = fake(rig).feedback()
    stale = dataclasses.replace(good, age_s=(0.0, S.feedback_timeout_s + 0.1))
    out = rig.core.step(rig.now, stale)
    assert out.phase == "fault" and not out.send
    assert "right arm" in str(out.events[-1].detail["reason"])


def test_implausible_feedback_is_a_fault_and_nothing_moves_until_it_stops() -> None:
    rig = embraced_rig()
    core = rig.core
    good = fake(rig).feedback()
    bad = dataclasses.replace(good, implausible="joint 2 jumped 30.0° in 10 ms")
    out = core.step(rig.now, bad)
    assert out.phase == "fault" and not out.send
    assert "implausible" in str(out.events[-1].detail["reason"])
    t = rig.now
    for i in range(100):  # plausible again, but the fault holds recover_s
        out = core.step(t + 0.01 * (i + 1), good if i % 10 else bad)
        assert not out.send
    for i in range(round(S.recover_s / 0.01) + 2):
        out = core.step(t + 1.1 + 0.01 * i, good)
    assert out.send and out.phase == "releasing"


def test_a_joint_that_does_not_follow_its_commands_is_a_fault() -> None:
    rig = embraced_rig()
    rig.send("release", "r")
    arms = fake(rig)
    stuck = arms.angles.copy()
    for _ in range(round((S.tracking_fault_s + 1.0) / 0.01)):
        arms.angles = stuck.copy()  # the driver reports the same angles whatever is sent
        rig.step()
    faults = [e for e in rig.events if e.kind == "fault"]
    assert faults and "driven" in str(faults[0].detail["reason"])


def test_one_spike_seen_on_two_ticks_counts_once_in_the_contact_filter() -> None:
    """The driver's latest reading stays fresh for a while: a tick that finds the same
    reading again must not add it to the 3-reading mean a second time."""
    rig = Rig()
    rig.send("invite", "i")
    rig.run_until("invite_reached", 20)
    rig.send("embrace", "e", height_m=1.66)
    rig.run(0.1)
    core, t = rig.core, rig.now
    angles = fake(rig).angles.copy()
    quiet = np.zeros((2, 6))
    spike = torque_on(0, SHOULDER, 3 * S.stop_shoulder_nm)
    for stamp, torque in ((0.01, quiet), (0.02, quiet), (0.03, spike), (0.03, spike)):
        t += 0.01
        core.step(t, Feedback(angles, torque, (0.0, 0.0), stamps=(stamp, stamp)))
    assert core.phase == "closing" and not core.motion.on_body.any()
    t += 0.01
    core.step(t, Feedback(angles, spike, (0.0, 0.0), stamps=(0.04, 0.04)))
    assert core.motion.on_body[0, SHOULDER]


def test_a_lean_back_while_closing_lets_go_at_once() -> None:
    """Closing is a holding phase: one reading over the plain threshold releases there too."""
    rig = Rig()
    arms = fake(rig)
    arms.contact_inward_deg = {j: 30.0 for j in INVOLVED}
    rig.send("invite", "i")
    rig.run_until("invite_reached", 20)
    rig.send("embrace", "e", height_m=1.66)
    for _ in range(400):  # the lifts go to the user's height first, then the arms close
        rig.step()
        if poses.closure_deg(arms.angles) > 10.0:
            break
    assert rig.phase() == "closing" and poses.closure_deg(arms.angles) > 5.0
    closure = poses.closure_deg(arms.angles)
    over = len(rig.log)
    arms.extra = lambda t: torque_on(1, SHOULDER, -(S.release_nm + 0.5))
    rig.step()
    released = [e for e in rig.events if e.kind == "released"]
    assert released and released[0].detail["reason"] == "torque"
    assert released[0].command_id == "e"
    assert released[0].detail["threshold_nm"] == S.release_nm
    assert len(rig.log) == over + 1 and rig.phase() == "releasing"
    arms.extra = None
    arms.contact_inward_deg = {}
    rig.run(1.0)
    assert poses.closure_deg(arms.angles) < closure - 2.0
    rig.run_until("at_rest", 20)


def test_every_command_kind_has_a_handler() -> None:
    assert set(commands.HANDLERS) == set(ArmCommandKind)
    rig = Rig()
    got = rig.send("dance", "d")
    assert got[0].kind == "refused" and "unknown command" in str(got[0].detail["reason"])


def test_the_transition_table_covers_every_phase_and_traps_nobody() -> None:
    assert set(phases.TRANSITIONS) == set(ArmPhase)
    for phase, following in phases.TRANSITIONS.items():
        if phase != ArmPhase.FAULT:
            assert ArmPhase.FAULT in following and phases.allowed(phase, ArmPhase.STOPPED)
        if phase in phases.HOLDING:
            assert ArmPhase.RELEASING in following
    # out of a fault: open (and rest), or back into a latched e-stop
    assert phases.TRANSITIONS[ArmPhase.FAULT] == {
        ArmPhase.REST,
        ArmPhase.RELEASING,
        ArmPhase.STOPPED,
    }
    assert phases.TRANSITIONS[ArmPhase.STOPPED] == {ArmPhase.MOVING, ArmPhase.FAULT}
    for start in ArmPhase:  # every phase has a way back to rest
        seen, todo = {start}, [start]
        while todo:
            for nxt in phases.TRANSITIONS[todo.pop()] - seen:
                seen.add(nxt)
                todo.append(nxt)
        assert ArmPhase.REST in seen, start


def test_the_transition_table_is_the_one_its_docstring_shows() -> None:
    assert phases.__doc__ is not None
    shown = {}
    for line in phases.__doc__.splitlines():
        name, arrow, rest = (part.strip() for part in line.partition("->"))
        if arrow and name in set(ArmPhase):
            shown[ArmPhase(name)] = {ArmPhase(p.strip()) for p in rest.split(",")}
    assert shown == {p: set(following) for p, following in phases.TRANSITIONS.items()}


def _without(phase: ArmPhase, *gone: ArmPhase) -> Any:
    """The transition table with some changes out of ``phase`` forbidden (a controller bug)."""
    return mock.patch.dict(phases.TRANSITIONS, {phase: phases.TRANSITIONS[phase] - set(gone)})


def test_an_impossible_phase_change_is_a_fault_that_ends_open() -> None:
    rig = embraced_rig()
    before = fake(rig).angles.copy()
    with _without(ArmPhase.EMBRACED, ArmPhase.GESTURE):
        got = rig.send("gesture", "g", gesture="pat")
        assert rig.phase() == "fault"
        faults = [e for e in got if e.kind == "fault"]
        assert faults and "impossible phase change embraced -> gesture" in str(
            faults[0].detail["reason"]
        )
        out = rig.step()
        assert not out.send and not out.velocities_dps.any()
    opened = rig.run_until("released", S.recover_s + 0.2)
    assert opened.detail["reason"] == "recovered"
    rig.run(0.5)
    outward = (before - fake(rig).angles) * poses.INWARD
    assert (outward[:, [SHOULDER, ELBOW]] > 2.0).all()
    rig.run_until("at_rest", 30)


def test_a_release_is_answered_even_when_its_phase_change_is_impossible(
    caplog: pytest.LogCaptureFixture,
) -> None:
    rig = embraced_rig()
    with (
        caplog.at_level(logging.ERROR, "huggiebot.arms"),
        _without(ArmPhase.EMBRACED, ArmPhase.RELEASING),
    ):
        got = [e.kind for e in rig.send("release", "r")]
    assert got == ["accepted", "fault", "released"] and rig.phase() == "fault"
    assert "impossible phase change embraced -> releasing" in caplog.text
    assert not rig.step().send
    rig.run_until("at_rest", 30)
