"""The JACO hug controller as plain Python: commands and joint feedback in, joint velocity
commands and events out. No bus, no clock, no threads: the shell passes ``now`` (seconds on
its loop clock) into every call.

    rest --invite--> inviting --embrace--> closing --all four joints stopped--> embraced
    embraced --gesture--> gesture --done--> embraced      (rub, pat, fixed squeeze)
    embraced --squeeze_start--> squeezing --squeeze_stop--> embraced   (held squeeze)
    closing/embraced/gesture/squeezing --lean back | release | watchdog--> releasing --> rest
    any --estop--> stopped (still, then opens slowly) --rest--> moving --> rest
    any --feedback lost or implausible, tracking lost--> fault (silent) --feedback back--> ...
        ... releasing --> rest (or rest at once, if the arms are there)

The safe state is open: every failure ends with the arms open. A fault sends nothing, so the
driver, which hears no command, opens the arms by itself (the driver contract, docs/arms.md);
once feedback is fresh and plausible again for ``recover_s`` the controller opens them itself
and goes to rest. ``release`` is accepted in every phase and always answered ``released``.

Every move is a jerk-limited reference (``motion``) plus gesture offsets (``gestures``); the
velocity sent is the reference's velocity plus ``position_gain`` times its position error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from common.fields import Scalar
from services.arms import gestures, poses
from services.arms.contact import ContactStop, lean_back
from services.arms.gestures import OffsetTrack
from services.arms.limits import (
    ARMS,
    ELBOW,
    INVOLVED,
    LIFT,
    SHAPE,
    SHOULDER,
    VELOCITY_LIMITS,
    Pose,
    joint_label,
    outside_limits,
    too_fast,
)
from services.arms.motion import JerkLimitedReference, joint_delta, wrap_deg
from services.arms.release import ReleaseThreshold
from services.arms.settings import ArmsSettings

HOLDING = frozenset({"closing", "embraced", "gesture", "squeezing"})
"""Phases in which the arms are around (or closing on) a person."""
QUIET_GRACE_S = 5.0
"""With the arms at rest, feedback may pause this long before it is a fault: a short gap
harms nobody when nothing moves and nobody is held."""
AT_POSE_DEG = 3.0
OPEN_DEG = 2.0
"""Raised arms no further inward than this of the hug request pose are open."""
RAISED_DEG = 20.0
"""An arm lifted this far above rest may be around a person; lower, it hangs at the side."""
WAITING = "waiting for joint feedback from the arm driver"
PLAUSIBLE_HEIGHT_M = (0.5, 2.6)


@dataclass(frozen=True)
class Command:
    id: str
    kind: str
    params: Mapping[str, Scalar] = field(default_factory=dict)


@dataclass(frozen=True)
class Event:
    kind: str
    command_id: str
    detail: dict[str, Scalar] = field(default_factory=dict)


@dataclass(frozen=True)
class Feedback:
    """The latest reading of both arms and how old each arm's reading is."""

    angles_deg: Pose
    torques_nm: Pose
    age_s: tuple[float, float]
    stamps: tuple[float, float] | None = None
    """When each arm's reading arrived; a tick that finds the same stamp saw no new reading
    (None: every step brings new readings, as in lockstep simulations)."""
    implausible: str | None = None
    """Why a reading since the last step was refused as impossible, if one was."""


@dataclass(frozen=True)
class Output:
    velocities_dps: Pose
    phase: str
    events: list[Event]
    reference_deg: Pose | None
    send: bool = True
    """False: send the driver nothing, so that it opens the arms on its own."""


class ArmController:
    """One controller for both arms; see the module docstring for the phases."""

    def __init__(self, settings: ArmsSettings, now: float) -> None:
        self.s = settings
        self.phase = "fault"
        self.fault_reason = WAITING
        self.last_fresh_s = now
        self.last_bad_s = -math.inf
        self.last_stamps: tuple[float, float] | None = None
        self.new_readings: tuple[bool, bool] = (True, True)
        self.tracking_since: float | None = None
        self.estop_open_at: float | None = None
        self.last_step_s: float | None = None
        self.ref: JerkLimitedReference | None = None
        self.measured: Pose | None = None
        self.torques: Pose = np.zeros(SHAPE)
        self.fresh = False
        self.waypoints: list[Pose] = []
        self.plan_id = ""
        self.hold_id = ""
        self.stopped = np.zeros(SHAPE, dtype=bool)
        self.stop_detail: dict[str, Scalar] = {}
        self.closing_since = 0.0
        self.height_m: float | None = None
        self.discrete: OffsetTrack | None = None
        self.discrete_id = ""
        self.held: OffsetTrack | None = None
        self.held_id = ""
        self.last_heartbeat_s = now
        self.behavior_gone = False
        thresholds = np.zeros(SHAPE)
        thresholds[:, SHOULDER] = settings.stop_shoulder_nm
        thresholds[:, ELBOW] = settings.stop_elbow_nm
        self.contact = ContactStop(thresholds, settings.stop_window)
        self.release = ReleaseThreshold(settings)
        self._events: list[Event] = []

    # ------------------------------------------------------------------ inputs from the shell
    def heartbeat(self, now: float) -> None:
        """The behavior service's logic is working (its heartbeat or a command arrived)."""
        self.last_heartbeat_s = max(self.last_heartbeat_s, now)
        self.behavior_gone = False

    def behavior_lost(self) -> None:
        """The behavior service's liveliness token vanished."""
        self.behavior_gone = True

    def command(self, cmd: Command, now: float) -> list[Event]:
        """Carry out or refuse one command; returns the events it causes at once."""
        self.heartbeat(now)
        refusal = self._refusal(cmd)
        if refusal is not None:
            return [self._refused(cmd, refusal)]
        handler = getattr(self, f"_on_{cmd.kind}")
        events: list[Event] = handler(cmd, now)
        return events

    def summary(self) -> dict[str, Scalar]:
        """For the service's status: what the arms are doing and why."""
        out: dict[str, Scalar] = {"phase": self.phase, "feedback": self.fresh}
        if self.fault_reason:
            out["fault"] = self.fault_reason
        if self.discrete is not None:
            out["gesture"] = self.discrete.name
        if self.held is not None:
            out["squeezing"] = True
        return out

    def step(self, now: float, feedback: Feedback | None) -> Output:
        """One control period: safety rules first, then progress, then the velocity command."""
        dt = self._dt(now)
        self._take_feedback(now, feedback)
        if self.phase == "fault" or self.ref is None:
            return self._silent_output()
        if not self.fresh:
            return self._idle_output()
        self.release.note(now, self.torques)
        if self.phase == "stopped":
            self._stopped(now)
            if not self.waypoints:
                return self._idle_output()
        elif self.phase in HOLDING:
            self._safety(now)
        if self.phase == "closing":
            self._closing(now)
        self._gestures(now)
        self.ref.step(dt)
        self._arrivals(now)
        out = self._drive(now)
        if self._tracking_lost(now, out):
            return self._silent_output()
        return out

    # ---------------------------------------------------------------------------- feedback
    def _dt(self, now: float) -> float:
        period = 1.0 / self.s.rate_hz
        last, self.last_step_s = self.last_step_s, now
        return period if last is None else min(max(now - last, 0.0), 3 * period)

    def _take_feedback(self, now: float, fb: Feedback | None) -> None:
        fresh = fb is not None and max(fb.age_s) <= self.s.feedback_timeout_s
        if fb is not None and fb.implausible is not None:
            self._bad(now, f"implausible joint feedback: {fb.implausible}")
            fresh = False
        new = (True, True)
        if fb is not None and fresh:
            self.measured = fb.angles_deg.astype(np.float64)
            self.torques = fb.torques_nm.astype(np.float64)
            self.last_fresh_s = now
            if fb.stamps is not None:
                last = self.last_stamps
                new = (
                    (True, True)
                    if last is None
                    else (fb.stamps[0] != last[0], fb.stamps[1] != last[1])
                )
                self.last_stamps = fb.stamps
        elif (fb is None or fb.implausible is None) and (
            self.phase != "rest" or now - self.last_fresh_s > QUIET_GRACE_S
        ):
            self._bad(now, _lost_why(fb))
        self.fresh = fresh
        self.new_readings = new
        if self.phase == "fault" and fresh and now - self.last_bad_s >= self.s.recover_s:
            self._recover()

    def _bad(self, now: float, why: str) -> None:
        """Feedback cannot be trusted: a fault, which sends nothing (the driver then opens)."""
        self.last_bad_s = now
        if self.phase == "fault":
            return
        was_holding = self.phase in HOLDING
        self._clear_motion()
        self.phase = "fault"
        self.fault_reason = why
        self.tracking_since = None
        self.estop_open_at = None
        self._emit("fault", self.hold_id if was_holding else self.plan_id, reason=why)

    def _recover(self) -> None:
        """Feedback is back and believable: open from wherever the arms are, then rest."""
        assert self.measured is not None
        after = self.fault_reason
        self.fault_reason = ""
        self.ref = JerkLimitedReference(self.measured, self.s.accel_dps2, self.s.jerk_dps3)
        if at_pose(self.measured, poses.REST):
            self.phase = "rest"
            if after != WAITING:
                self._emit("at_rest", "", after=after)
            return
        reason = "startup" if after == WAITING else "recovered"
        self.ref.accel, self.ref.jerk = self.s.release_accel_dps2, self.s.release_jerk_dps3
        self.phase = "releasing"
        self.plan_id = ""
        self.waypoints = poses.opening_waypoints(self.measured)
        self._head_for(self.waypoints[0])
        self._emit("released", self.hold_id, reason=reason, after=after)

    def _silent_output(self) -> Output:
        events, self._events = self._events, []
        return Output(np.zeros(SHAPE), self.phase, events, None, send=False)

    def _idle_output(self) -> Output:
        if self.ref is not None and self.measured is not None and self.fresh:
            self.ref.reset(self.measured)
        events, self._events = self._events, []
        return Output(np.zeros(SHAPE), self.phase, events, None)

    def _tracking_lost(self, now: float, out: Output) -> bool:
        """The arm is not where it is driven to be, for longer than a stall or a hiccup: the
        feedback or the driver is wrong, and nothing it does can be trusted."""
        assert self.measured is not None
        if out.reference_deg is None:
            return False
        error = np.abs(joint_delta(out.reference_deg, self.measured))
        if float(error.max()) <= self.s.tracking_fault_deg:
            self.tracking_since = None
            return False
        if self.tracking_since is None:
            self.tracking_since = now
        if now - self.tracking_since < self.s.tracking_fault_s:
            return False
        arm, joint = (int(i) for i in np.unravel_index(int(np.argmax(error)), SHAPE))
        self._bad(
            now,
            f"{joint_label(arm, joint)} is {float(error[arm, joint]):.1f}° from where it is "
            f"driven for {now - self.tracking_since:.2f} s",
        )
        self._events = out.events + self._events
        return True

    # ----------------------------------------------------------------------------- safety
    def _safety(self, now: float) -> None:
        why = self._watchdog(now)
        if why is not None:
            self._release(now, "watchdog", {"behavior": why})
            return
        lean = lean_back(self.torques, self.release.limits(now))
        if lean is not None:
            self._release(now, "torque", lean.detail())

    def _watchdog(self, now: float) -> str | None:
        """Why behavior can no longer be trusted with the person, or None."""
        silent = now - self.last_heartbeat_s
        if self.behavior_gone:
            return "token gone"
        return f"silent for {silent:.1f} s" if silent > self.s.watchdog_s else None

    def _stopped(self, now: float) -> None:
        """After an emergency stop: stand still a moment, then open slowly (at once if the
        person leans back), and hold there until ``rest``."""
        assert self.measured is not None
        if self.estop_open_at is None:
            return
        leaning = lean_back(self.torques, np.full(SHAPE, self.s.release_nm)) is not None
        if now >= self.estop_open_at or leaning:
            self._open_in_place(self.s.estop_open_dps)

    def _open_in_place(self, speed_dps: float) -> None:
        """Open to the hug request at the arms' lift, staying in this phase (stopped)."""
        assert self.ref is not None and self.measured is not None
        self.estop_open_at = None
        if is_open(self.measured):
            return
        self.ref.reset(self.measured)
        self.ref.accel, self.ref.jerk = self.s.accel_dps2, self.s.jerk_dps3
        self.waypoints = poses.opening_waypoints(self.measured)[:1]
        self._head_for(self.waypoints[0], speed_dps)

    # ---------------------------------------------------------------------------- closing
    def _closing(self, now: float) -> None:
        assert self.ref is not None and self.measured is not None
        for arm, joint, mean in self.contact.update(self.torques, self.new_readings):
            if self.stopped[arm, joint]:
                continue
            self.stopped[arm, joint] = True
            at = self.measured[arm, joint]
            target = at + self.s.final_offset_deg * poses.INWARD[arm, joint]
            mask = np.zeros(SHAPE, dtype=bool)
            mask[arm, joint] = True
            hold = self.ref.p.copy()
            hold[arm, joint] = target
            self.ref.reset(hold, mask)
            label = joint_label(arm, joint)
            self.stop_detail[f"{label}_deg"] = round(float(at), 2)
            self.stop_detail[f"{label}_nm"] = round(mean, 2)
            self.stop_detail[f"{label}_stopped"] = True
        moving = ~self.stopped
        if len(self.waypoints) > 1 and self._near_waypoint(moving):
            self.waypoints.pop(0)
            self._head_for(self.waypoints[0])
        involved_done = all(self.stopped[a, j] for a, j in INVOLVED)
        others = np.ones(SHAPE, dtype=bool)
        for a, j in INVOLVED:
            others[a, j] = False
        finished = len(self.waypoints) == 1 and self.ref.settled(moving)
        if finished or (involved_done and self.ref.settled(others)):
            self._closed(now)

    def _near_waypoint(self, moving: np.ndarray) -> bool:
        assert self.ref is not None
        blend = 3.0
        return bool((np.abs(self.ref.remaining()) <= blend)[moving].all())

    def _closed(self, now: float) -> None:
        assert self.ref is not None and self.measured is not None
        detail: dict[str, Scalar] = {}
        for a, j in INVOLVED:
            label = joint_label(a, j)
            detail[f"{label}_stopped"] = bool(self.stopped[a, j])
            detail[f"{label}_deg"] = self.stop_detail.get(
                f"{label}_deg", round(float(self.measured[a, j]), 2)
            )
            if f"{label}_nm" in self.stop_detail:
                detail[f"{label}_nm"] = self.stop_detail[f"{label}_nm"]
        detail["height_m"] = self.height_m
        detail["left_lift_deg"] = round(float(self.ref.target[0, 0]), 2)
        detail["right_lift_deg"] = round(float(self.ref.target[1, 0]), 2)
        detail["duration_s"] = round(now - self.closing_since, 3)
        self.waypoints = []
        self.ref.reset(self.ref.target.copy())
        self.phase = "embraced"
        self._emit("closed", self.hold_id, **detail)

    # --------------------------------------------------------------------------- gestures
    def _gestures(self, now: float) -> None:
        for attr, id_attr in (("discrete", "discrete_id"), ("held", "held_id")):
            track: OffsetTrack | None = getattr(self, attr)
            if track is not None and track.finished(now):
                setattr(self, attr, None)
                if attr == "held":
                    self.release.squeeze_ended()
                self._emit(
                    "gesture_finished",
                    getattr(self, id_attr),
                    gesture=track.name,
                    modal=track.modal,
                    duration_s=round(now - track.started_s, 3),
                    interrupted=False,
                )
        if self.phase in ("gesture", "squeezing", "embraced"):
            self.phase = self._hug_phase()

    def _hug_phase(self) -> str:
        if self.discrete is not None:
            return "gesture"
        return "squeezing" if self.held is not None else "embraced"

    def _tracks(self) -> list[OffsetTrack]:
        return [t for t in (self.discrete, self.held) if t is not None]

    # --------------------------------------------------------------------------- arrivals
    def _arrivals(self, now: float) -> None:
        assert self.ref is not None
        if self.phase not in ("moving", "inviting", "releasing", "stopped") or not self.waypoints:
            return
        last = len(self.waypoints) == 1
        if not last and self._near_waypoint(np.ones(SHAPE, dtype=bool)):
            self.waypoints.pop(0)
            self._head_for(self.waypoints[0])
            return
        if not (last and self.ref.settled()):
            return
        self.waypoints = []
        if self.phase == "inviting":
            self._emit("invite_reached", self.plan_id)
            return
        if self.phase == "stopped":
            return
        self.ref.accel, self.ref.jerk = self.s.accel_dps2, self.s.jerk_dps3
        self.phase = "rest"
        self._emit("at_rest", self.plan_id)

    # ------------------------------------------------------------------------------ drive
    def _drive(self, now: float) -> Output:
        assert self.ref is not None and self.measured is not None
        offset, offset_v, _ = gestures.total(self._tracks(), now)
        reference = self.ref.p + offset
        error = joint_delta(reference, self.measured)
        velocity = self.ref.v + offset_v + self.s.position_gain * error
        velocity = np.clip(velocity, -VELOCITY_LIMITS, VELOCITY_LIMITS)
        events, self._events = self._events, []
        return Output(velocity, self.phase, events, reference)

    # ---------------------------------------------------------------------------- planning
    def _head_for(self, target: Pose, speed_dps: float | None = None) -> None:
        assert self.ref is not None
        goal = target.copy()
        goal[self.stopped] = self.ref.target[self.stopped]
        self.ref.go(goal, np.full(SHAPE, speed_dps or self.s.cruise_dps))

    def _plan(self, phase: str, cmd: Command, waypoints: list[Pose]) -> None:
        assert self.ref is not None
        self.phase = phase
        self.plan_id = cmd.id
        self.waypoints = [w.copy() for w in waypoints]
        self._head_for(self.waypoints[0])

    def _clear_motion(self) -> None:
        self.waypoints = []
        self.discrete = self.held = None
        self.stopped[:] = False
        self.stop_detail = {}
        self.contact.clear()
        self.release.clear()

    def _fold_offsets(self, now: float) -> None:
        """Make the running gestures part of the reference, so dropping them is smooth."""
        assert self.ref is not None
        p, v, a = gestures.total(self._tracks(), now)
        self.ref.p, self.ref.v, self.ref.a = self.ref.p + p, self.ref.v + v, self.ref.a + a
        for track, cmd_id in ((self.discrete, self.discrete_id), (self.held, self.held_id)):
            if track is not None:
                self._emit(
                    "gesture_finished",
                    cmd_id,
                    gesture=track.name,
                    modal=track.modal,
                    duration_s=round(now - track.started_s, 3),
                    interrupted=True,
                )
        self.discrete = self.held = None

    def _release(self, now: float, reason: str, extra: Mapping[str, Scalar]) -> None:
        """Let go at once: from where the arms are, open outward, then go to rest."""
        assert self.ref is not None and self.measured is not None
        self._fold_offsets(now)
        self.ref.reset(self.measured)
        self.ref.accel, self.ref.jerk = self.s.release_accel_dps2, self.s.release_jerk_dps3
        hold_id = self.hold_id
        self._clear_motion()
        self.phase = "releasing"
        self.waypoints = poses.opening_waypoints(self.measured)
        self._head_for(self.waypoints[0])
        self._emit("released", hold_id, reason=reason, **extra)

    # ---------------------------------------------------------------------------- refusals
    def _refusal(self, cmd: Command) -> str | None:
        """Why a command cannot be carried out now, or None (phase rules only; the plans'
        own limit checks come in each handler)."""
        if cmd.kind in ("estop", "release"):
            return None
        if not hasattr(self, f"_on_{cmd.kind}"):
            return f"unknown command {cmd.kind!r}"
        if self.phase == "fault" or self.ref is None:
            return (
                f"fault ({self.fault_reason}): the arms open and rest by themselves once it clears"
            )
        if not self.fresh:
            return "no joint feedback from the arm driver"
        if self.phase == "stopped" and cmd.kind != "rest":
            return "emergency stop: send rest to re-arm"
        if cmd.kind in ("invite", "embrace") and self.phase in HOLDING:
            return f"holding a person ({self.phase}): release first"
        if (
            cmd.kind in ("invite", "embrace")
            and self.phase == "releasing"
            and len(self.waypoints) > 1
        ):
            return "letting someone go: wait until the arms are open"
        if cmd.kind in ("gesture", "squeeze_start") and self.phase not in HOLDING - {"closing"}:
            return f"not embracing anyone (phase {self.phase})"
        return None

    def _refused(self, cmd: Command, why: str) -> Event:
        return Event("refused", cmd.id, {"command": cmd.kind, "reason": why})

    def _accept(self, cmd: Command, **detail: Scalar) -> None:
        self._emit("accepted", cmd.id, command=cmd.kind, **detail)

    def _emit(self, kind: str, command_id: str, **detail: Scalar) -> None:
        self._events.append(Event(kind, command_id, dict(detail)))

    def _drain(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    # ---------------------------------------------------------------------------- commands
    def _on_estop(self, cmd: Command, now: float) -> list[Event]:
        """Stop every joint now; after ``estop_open_after_s`` open slowly, so nobody stays
        held by a stopped robot. In a fault the driver is already opening them."""
        hold_id = self.hold_id
        was = self.phase
        self._clear_motion()
        self._accept(cmd)
        self._emit("released", hold_id or cmd.id, reason="estop", was=was)
        if self.phase == "fault" or self.ref is None or self.measured is None:
            return self._drain()
        self.ref.reset(self.measured)
        self.phase = "stopped"
        self.estop_open_at = now + self.s.estop_open_after_s
        return self._drain()

    def _on_rest(self, cmd: Command, now: float) -> list[Event]:
        assert self.ref is not None and self.measured is not None
        if self.phase in HOLDING:
            self._accept(cmd)
            self._release(now, "command", {"by": "rest"})
            self.plan_id = cmd.id
            return self._drain()
        self._accept(cmd)
        if self.phase == "rest":
            self._emit("at_rest", cmd.id)
            return self._drain()
        self._clear_motion()
        self.estop_open_at = None
        self.ref.reset(self.measured)
        self.ref.accel, self.ref.jerk = self.s.accel_dps2, self.s.jerk_dps3
        self._plan("moving", cmd, poses.opening_waypoints(self.measured))
        return self._drain()

    def _on_invite(self, cmd: Command, now: float) -> list[Event]:
        assert self.ref is not None
        self._accept(cmd)
        if self.phase == "inviting" and not self.waypoints:
            self.plan_id = cmd.id
            self._emit("invite_reached", cmd.id)
            return self._drain()
        self.ref.accel, self.ref.jerk = self.s.accel_dps2, self.s.jerk_dps3
        self._plan("inviting", cmd, [poses.HUG_REQUEST])
        return self._drain()

    def _on_embrace(self, cmd: Command, now: float) -> list[Event]:
        assert self.ref is not None
        raw = cmd.params.get("height_m")
        if raw is None:
            height = self.s.default_height_m
        elif isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            return [self._refused(cmd, f"height_m {raw!r} is not a number")]
        elif not PLAUSIBLE_HEIGHT_M[0] <= raw <= PLAUSIBLE_HEIGHT_M[1]:
            lo, hi = PLAUSIBLE_HEIGHT_M
            return [self._refused(cmd, f"height_m {raw} is not a person's height ({lo}-{hi} m)")]
        else:
            height = float(raw)
        waypoints = poses.embrace_waypoints(height, self.s)
        if self.phase not in ("inviting",):
            waypoints.insert(0, poses.HUG_REQUEST)
        for w in waypoints:
            why = outside_limits(w, self.s.limit_margin_deg)
            if why is not None:
                return [self._refused(cmd, f"embrace: {why}")]
        self._clear_motion()
        self.height_m = height
        self.hold_id = cmd.id
        self.closing_since = now
        self.ref.accel, self.ref.jerk = self.s.accel_dps2, self.s.jerk_dps3
        self._accept(cmd, height_m=height, defaulted=raw is None)
        self._plan("closing", cmd, waypoints)
        return self._drain()

    def _on_gesture(self, cmd: Command, now: float) -> list[Event]:
        name = cmd.params.get("gesture")
        if name not in gestures.GESTURE_NAMES:
            known = ", ".join(gestures.GESTURE_NAMES)
            return [self._refused(cmd, f"unknown gesture {name!r}; the arms know {known}")]
        if self.discrete is not None:
            return [self._refused(cmd, f"a {self.discrete.name} is still running")]
        if name == "squeeze" and self.held is not None:
            return [self._refused(cmd, "already squeezing")]
        track = gestures.fixed(str(name), now, self.s.gesture_s)
        why = self._check_track(track)
        if why is not None:
            return [self._refused(cmd, why)]
        self.discrete, self.discrete_id = track, cmd.id
        self.release.gesture_started(now, self.s.gesture_s)
        self._accept(cmd, gesture=track.name)
        self._emit("gesture_started", cmd.id, gesture=track.name, duration_s=self.s.gesture_s)
        self.phase = self._hug_phase()
        return self._drain()

    def _on_squeeze_start(self, cmd: Command, now: float) -> list[Event]:
        if self.held is not None and not self.held.easing:
            return [self._refused(cmd, "already squeezing")]
        if self.discrete is not None and self.discrete.name == "squeeze":
            return [self._refused(cmd, "a fixed squeeze is still running")]
        track = gestures.held_squeeze(now, self.s.squeeze_ramp_s)
        why = self._check_track(track, replacing_held=True)
        if why is not None:
            return [self._refused(cmd, why)]
        if self.held is not None:  # easing off an earlier squeeze: tighten again from there
            track.segments[0] = gestures.Segment(
                now, self.s.squeeze_ramp_s, self.held.sample(now)[0], gestures.squeeze_offset()
            )
        self.held, self.held_id = track, cmd.id
        self.release.squeeze_started(now)
        self._accept(cmd, gesture="squeeze")
        self._emit("gesture_started", cmd.id, gesture="squeeze", modal=True)
        self.phase = self._hug_phase()
        return self._drain()

    def _on_squeeze_stop(self, cmd: Command, now: float) -> list[Event]:
        if self.held is None or self.held.easing:
            return [self._refused(cmd, "not squeezing")]
        self.held.ease_off(now, self.s.squeeze_ramp_s)
        self._accept(cmd)
        return self._drain()

    def _on_release(self, cmd: Command, now: float) -> list[Event]:
        """Accepted in every phase and always answered ``released``."""
        reason = cmd.params.get("reason")
        self._accept(cmd)
        if self.phase in HOLDING and self.fresh:
            self._release(now, "command", {"asked": str(reason)} if reason else {})
            self.plan_id = cmd.id
            return self._drain()
        self._emit("released", cmd.id, reason="command", holding=False, phase=self.phase)
        if self.ref is None or self.measured is None or self.phase == "fault" or not self.fresh:
            return self._drain()  # the driver opens on its own; recovery opens the rest
        if self.phase == "rest":
            self._emit("at_rest", cmd.id)
        elif self.phase == "stopped":
            self._open_in_place(self.s.cruise_dps)
        elif self.phase == "inviting":
            self._clear_motion()
            self.ref.reset(self.measured)
            self._plan("releasing", cmd, poses.opening_waypoints(self.measured))
        return self._drain()

    def _check_track(self, track: OffsetTrack, replacing_held: bool = False) -> str | None:
        """Whether a new gesture, on top of those running, stays inside the JACO's limits."""
        assert self.ref is not None
        others = [t for t in self._tracks() if not (replacing_held and t is self.held)]
        lo, hi = gestures.extremes([*others, track])
        base = self.ref.p
        moving = (lo != 0) | (hi != 0)
        for bound in (base + lo, base + hi):
            why = outside_limits(bound, self.s.limit_margin_deg, only=moving)
            if why is not None:
                return f"{track.name}: {why}"
        peak = track.peak_speed()
        for other in others:
            peak = peak + other.peak_speed()
        return too_fast(peak, track.name)


def _lost_why(fb: Feedback | None) -> str:
    if fb is None:
        return "no joint feedback from the arm driver"
    arm = ARMS[int(np.argmax(fb.age_s))]
    return f"no joint feedback from the {arm} arm for {max(fb.age_s):.2f} s"


def at_pose(current: Pose, target: Pose) -> bool:
    return bool(np.abs(joint_delta(target, current)).max() <= AT_POSE_DEG)


def is_open(current: Pose) -> bool:
    """Around nobody: each arm hangs at the side, or is raised but no further in than the
    hug request pose."""
    raised = wrap_deg(current[:, LIFT] - poses.REST[:, LIFT]) * poses.UP[:, LIFT] > RAISED_DEG
    if not raised.any():
        return True
    return poses.closure_deg(current) <= OPEN_DEG
