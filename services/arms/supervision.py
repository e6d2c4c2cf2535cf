"""The safety rules the controller applies every control period, before any progress: trust in
the driver's feedback (and recovery once it is back, into the latched e-stop if one is), the
watchdog on behavior, the lean-back release and the tracking check.

Each rule is a module-level function the controller calls by name, so that
tests/unit/test_safety_rules_are_tested.py can switch each one off and see a test fail.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.messages import ArmPhase
from services.arms import poses
from services.arms.contact import lean_back
from services.arms.interface import Feedback, Output
from services.arms.limits import ARMS, SHAPE, joint_label
from services.arms.motion import JerkLimitedReference, joint_delta

if TYPE_CHECKING:
    from services.arms.core import ArmController

QUIET_GRACE_S = 5.0
"""With the arms at rest, feedback may pause this long before it is a fault: a short gap
harms nobody when nothing moves and nobody is held."""
WAITING = "waiting for joint feedback from the arm driver"


# ------------------------------------------------------------------------------- feedback
def take_feedback(c: ArmController, now: float, fb: Feedback | None) -> None:
    """Keep a fresh, plausible reading; anything else is a fault (at rest, after a grace)."""
    w = c.feedback
    fresh = fb is not None and max(fb.age_s) <= c.s.feedback_timeout_s
    if fb is not None and fb.implausible is not None:
        c.fault(now, f"implausible joint feedback: {fb.implausible}")
        fresh = False
    new = (True, True)
    if fb is not None and fresh:
        w.measured = fb.angles_deg.astype(np.float64)
        w.torques = fb.torques_nm.astype(np.float64)
        w.last_fresh_s = now
        if fb.stamps is not None:
            last = w.stamps
            new = (
                (True, True) if last is None else (fb.stamps[0] != last[0], fb.stamps[1] != last[1])
            )
            w.stamps = fb.stamps
    elif (fb is None or fb.implausible is None) and (
        c.phase != ArmPhase.REST or now - w.last_fresh_s > QUIET_GRACE_S
    ):
        c.fault(now, _lost_why(fb))
    w.fresh = fresh
    w.new_readings = new
    if c.phase == ArmPhase.FAULT and fresh and now - w.last_bad_s >= c.s.recover_s:
        recover(c)


def recover(c: ArmController) -> None:
    """Feedback is back and believable: open from wherever the arms are, then rest; under a
    latched e-stop, open and stay ``stopped``."""
    measured = c.measured()
    after = c.fault_reason
    c.fault_reason = ""
    c.motion.ref = JerkLimitedReference(measured, c.s.accel_dps2, c.s.jerk_dps3)
    if c.estop_latched:
        c.stop_and_open(c.feedback.last_fresh_s)
        c.emit("stopped", "", by=c.estop_by, after=after)
        return
    if poses.at_pose(measured, poses.REST):
        c.enter(ArmPhase.REST)
        if after != WAITING:
            c.emit("at_rest", "", after=after)
        return
    reason = "startup" if after == WAITING else "recovered"
    c.open_from_here(c.feedback.last_fresh_s, ArmPhase.RELEASING)
    c.motion.command_id = ""
    c.emit("released", c.hug.embrace_id, reason=reason, after=after)


def tracking_lost(c: ArmController, now: float, out: Output) -> bool:
    """The arm is not where it is driven to be, for longer than a stall or a hiccup: the
    feedback or the driver is wrong, and nothing it does can be trusted."""
    measured, w = c.measured(), c.feedback
    if out.reference_deg is None:
        return False
    error = np.abs(joint_delta(out.reference_deg, measured))
    if float(error.max()) <= c.s.tracking_fault_deg:
        w.off_track_since = None
        return False
    if w.off_track_since is None:
        w.off_track_since = now
    if now - w.off_track_since < c.s.tracking_fault_s:
        return False
    arm, joint = (int(i) for i in np.unravel_index(int(np.argmax(error)), SHAPE))
    c.fault(
        now,
        f"{joint_label(arm, joint)} is {float(error[arm, joint]):.1f}° from where it is "
        f"driven for {now - w.off_track_since:.2f} s",
    )
    c.requeue(out.events)
    return True


def _lost_why(fb: Feedback | None) -> str:
    if fb is None:
        return "no joint feedback from the arm driver"
    arm = ARMS[int(np.argmax(fb.age_s))]
    return f"no joint feedback from the {arm} arm for {max(fb.age_s):.2f} s"


# ------------------------------------------------------------------------- with a person
def guard(c: ArmController, now: float) -> None:
    """Around a person: let go if behavior is gone or silent, or on one reading over the
    release threshold (the person leaning back)."""
    why = watchdog(c, now)
    if why is not None:
        c.let_go(now, "watchdog", {"behavior": why})
        return
    lean = lean_back(c.feedback.torques, c.release.limits(now))
    if lean is not None:
        c.let_go(now, "torque", lean.detail())


def watchdog(c: ArmController, now: float) -> str | None:
    """Why behavior can no longer be trusted with the person, or None."""
    return c.behavior.untrusted(now, c.s.watchdog_s)
