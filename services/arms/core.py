"""The JACO hug controller as plain Python: commands and joint feedback in, joint velocity
commands and events out. No bus, no clock, no threads: the shell passes ``now`` (seconds on
its loop clock) into every call.

    rest --invite--> inviting --embrace--> closing --all four joints stopped--> embraced
    embraced --gesture--> gesture --done--> embraced      (rub, pat, fixed squeeze)
    embraced --squeeze_start--> squeezing --squeeze_stop--> embraced   (held squeeze)
    closing/embraced/gesture/squeezing --lean back | release | watchdog--> releasing --> rest
    any --estop--> stopped --rest--> moving --> rest;  feedback lost --> fault --rest--> ...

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
    SHAPE,
    SHOULDER,
    VELOCITY_LIMITS,
    Pose,
    joint_label,
    outside_limits,
    too_fast,
)
from services.arms.motion import JerkLimitedReference, joint_delta
from services.arms.settings import ArmsSettings

HOLDING = frozenset({"closing", "embraced", "gesture", "squeezing"})
"""Phases in which the arms are around (or closing on) a person."""
QUIET_GRACE_S = 5.0
"""With the arms parked (or stopped), feedback may pause this long before it is a fault: at
start-up the driver may come up later, and a short gap harms nobody when nothing moves."""
AT_POSE_DEG = 3.0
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


@dataclass(frozen=True)
class Output:
    velocities_dps: Pose
    phase: str
    events: list[Event]
    reference_deg: Pose | None


class ArmController:
    """One controller for both arms; see the module docstring for the phases."""

    def __init__(self, settings: ArmsSettings, now: float) -> None:
        self.s = settings
        self.phase = "stopped"
        self.last_fresh_s = now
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
        self._events: list[Event] = []
        self.fault_reason = ""

    # ------------------------------------------------------------------ inputs from the shell
    def heartbeat(self, now: float) -> None:
        """The behavior service is alive (its status or a command arrived)."""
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
        if self.phase in ("stopped", "fault") or not self.fresh or self.ref is None:
            return self._idle_output()
        if self.phase in HOLDING:
            self._safety(now)
        if self.phase == "closing":
            self._closing(now)
        self._gestures(now)
        self.ref.step(dt)
        self._arrivals(now)
        return self._drive(now)

    # ---------------------------------------------------------------------------- feedback
    def _dt(self, now: float) -> float:
        period = 1.0 / self.s.rate_hz
        last, self.last_step_s = self.last_step_s, now
        return period if last is None else min(max(now - last, 0.0), 3 * period)

    def _take_feedback(self, now: float, fb: Feedback | None) -> None:
        fresh = fb is not None and max(fb.age_s) <= self.s.feedback_timeout_s
        if fb is not None and fresh:
            self.measured = fb.angles_deg.astype(np.float64)
            self.torques = fb.torques_nm.astype(np.float64)
            self.last_fresh_s = now
        if fresh and self.ref is None:
            self._first_feedback()
        elif not fresh:
            quiet = self.phase in ("rest", "stopped")
            if not quiet or now - self.last_fresh_s > QUIET_GRACE_S:
                self._lost_feedback(fb)
        self.fresh = fresh

    def _first_feedback(self) -> None:
        assert self.measured is not None
        self.ref = JerkLimitedReference(self.measured, self.s.accel_dps2, self.s.jerk_dps3)
        at_rest = np.abs(joint_delta(poses.REST, self.measured)).max() <= AT_POSE_DEG
        if self.phase in ("stopped", "fault"):
            self.phase = "rest" if at_rest else "stopped"
            self.fault_reason = ""

    def _lost_feedback(self, fb: Feedback | None) -> None:
        if self.phase == "fault":
            return
        if fb is None:
            why = "no joint feedback from the arm driver"
        else:
            arm = ARMS[int(np.argmax(fb.age_s))]
            why = f"no joint feedback from the {arm} arm for {max(fb.age_s):.2f} s"
        was_holding = self.phase in HOLDING
        self._clear_motion()
        self.phase = "fault"
        self.fault_reason = why
        self._emit("fault", self.hold_id if was_holding else self.plan_id, reason=why)

    def _idle_output(self) -> Output:
        if self.ref is not None and self.measured is not None and self.fresh:
            self.ref.reset(self.measured)
        events, self._events = self._events, []
        return Output(np.zeros(SHAPE), self.phase, events, None)

    # ----------------------------------------------------------------------------- safety
    def _safety(self, now: float) -> None:
        silent = now - self.last_heartbeat_s
        if self.behavior_gone or silent > self.s.watchdog_s:
            why = "token gone" if self.behavior_gone else f"silent for {silent:.1f} s"
            self._release(now, "watchdog", {"behavior": why})
            return
        gesturing = self.discrete is not None or self.held is not None
        limit = self.s.release_gesture_nm if gesturing else self.s.release_nm
        lean = lean_back(self.torques, limit)
        if lean is not None:
            self._release(now, "torque", lean.detail())

    # ---------------------------------------------------------------------------- closing
    def _closing(self, now: float) -> None:
        assert self.ref is not None and self.measured is not None
        for arm, joint, mean in self.contact.update(self.torques):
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
        if self.phase not in ("moving", "inviting", "releasing") or not self.waypoints:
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
    def _head_for(self, target: Pose) -> None:
        assert self.ref is not None
        goal = target.copy()
        goal[self.stopped] = self.ref.target[self.stopped]
        self.ref.go(goal, np.full(SHAPE, self.s.cruise_dps))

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
        if cmd.kind == "estop":
            return None
        if not hasattr(self, f"_on_{cmd.kind}"):
            return f"unknown command {cmd.kind!r}"
        if self.ref is None or not self.fresh:
            return self.fault_reason or "no joint feedback from the arm driver"
        if self.phase == "stopped" and cmd.kind != "rest":
            return "emergency stop: send rest to re-arm"
        if self.phase == "fault" and cmd.kind not in ("rest", "release"):
            return f"fault ({self.fault_reason}): send rest or release to re-arm"
        if cmd.kind in ("invite", "embrace") and self.phase in HOLDING:
            return f"holding a person ({self.phase}): release first"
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
        hold_id = self.hold_id
        was = self.phase
        self._clear_motion()
        if self.ref is not None and self.measured is not None:
            self.ref.reset(self.measured)
        self.phase = "stopped"
        self._accept(cmd)
        self._emit("released", hold_id or cmd.id, reason="estop", was=was)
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
        assert self.ref is not None and self.measured is not None
        reason = cmd.params.get("reason")
        self._accept(cmd)
        if self.phase in HOLDING:
            self._release(now, "command", {"asked": str(reason)} if reason else {})
            self.plan_id = cmd.id
            return self._drain()
        self._emit("released", cmd.id, reason="command", holding=False)
        if self.phase in ("inviting", "fault"):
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
