"""The JACO hug controller as plain Python: commands and joint feedback in, joint velocity
commands and events out. No bus, no clock, no threads: the shell passes ``now`` (seconds on
its loop clock) into every call.

    rest --invite--> inviting --embrace--> closing --all four joints stopped--> embraced
    embraced --gesture--> gesture --done--> embraced      (rub, pat, fixed squeeze)
    embraced --squeeze_start--> squeezing --squeeze_stop--> embraced   (held squeeze)
    closing/embraced/gesture/squeezing --lean back | release | watchdog--> releasing --> rest
    any --estop--> stopped (brakes, opens at once as a release does, stays open; latched)
        stopped --an operator's reset (arms/operator)--> moving --> rest
    any --feedback lost or implausible, tracking lost--> fault (silent) --feedback back--> ...
        ... releasing --> rest (or rest at once, if the arms are there), or stopped if latched

The emergency stop latches (``estop_latched``): until an operator's ``reset`` every command but
``release`` and ``estop`` is refused, whatever phase a fault or a recovery passes through
(IEC 60204-1: the reset is a deliberate, separate act, and no routine message is one).

The phases are ``common.messages.ArmPhase``; ``phases.TRANSITIONS`` lists every change allowed,
and each change is checked (``enter``): an impossible one is a bug, answered as a fault.

The safe state is open: every failure ends with the arms open. A fault sends nothing, so the
driver, which hears no command, opens the arms by itself (the driver contract, docs/arms.md);
once feedback is fresh and plausible again for ``recover_s`` the controller opens them itself
and goes to rest. ``release`` is accepted in every phase and always answered ``released``.

Every move is a jerk-limited reference (``motion``) plus gesture offsets (``gestures``); the
velocity sent is the reference's velocity plus ``position_gain`` times its position error.

This module holds the controller's state and the moves every part shares; the command
handlers are in ``commands``, the per-step safety rules in ``supervision``, the closing on a
body in ``closing``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from common.fields import Scalar
from common.messages import ArmCommandKind, ArmPhase
from services.arms import closing, commands, gestures, phases, poses, supervision
from services.arms.contact import ContactStop
from services.arms.interface import Command, Event, Feedback, Output
from services.arms.limits import ELBOW, SHAPE, SHOULDER, VELOCITY_LIMITS, Pose
from services.arms.motion import BLEND_DEG, JerkLimitedReference, joint_delta
from services.arms.phases import ImpossibleTransitionError
from services.arms.poses import is_open
from services.arms.release import ReleaseThreshold
from services.arms.settings import ArmsSettings
from services.arms.state import BehaviorWatch, FeedbackWatch, Gestures, Hug, Motion

__all__ = ["ArmController", "Command", "Event", "Feedback", "Output"]

log = logging.getLogger("huggiebot.arms")


class ArmController:
    """One controller for both arms; see the module docstring for the phases."""

    def __init__(self, settings: ArmsSettings, now: float) -> None:
        self.s = settings
        self._phase = ArmPhase.FAULT
        self.fault_reason = supervision.WAITING
        self.feedback = FeedbackWatch(last_fresh_s=now)
        self.behavior = BehaviorWatch(last_heartbeat_s=now)
        self.motion = Motion()
        self.hug = Hug()
        self.gestures = Gestures()
        thresholds = np.zeros(SHAPE)
        thresholds[:, SHOULDER] = settings.stop_shoulder_nm
        thresholds[:, ELBOW] = settings.stop_elbow_nm
        self.contact = ContactStop(thresholds, settings.stop_window)
        self.release = ReleaseThreshold(settings)
        self.estop_latched = False
        """An emergency stop was taken and no operator has reset it yet."""
        self.estop_by = ""
        self._last_step_s: float | None = None
        self._events: list[Event] = []

    @property
    def phase(self) -> ArmPhase:
        return self._phase

    # ------------------------------------------------------------------ inputs from the shell
    def heartbeat(self, now: float) -> None:
        """The behavior service's logic is working (its heartbeat or a command arrived)."""
        self.behavior.heartbeat(now)

    def behavior_lost(self) -> None:
        """The behavior service's liveliness token vanished."""
        self.behavior.gone = True

    def command(self, cmd: Command, now: float) -> list[Event]:
        """Carry out or refuse one of behavior's commands (each is also its heartbeat);
        returns the events it causes at once."""
        self.heartbeat(now)
        return self.operator_command(cmd, now)

    def operator_command(self, cmd: Command, now: float) -> list[Event]:
        """Carry out or refuse one command, without taking it for behavior's heartbeat (an
        operator's e-stop or reset; behavior's commands come through ``command``)."""
        try:
            return commands.carry_out(self, cmd, now)
        except ImpossibleTransitionError as bug:
            self._impossible(now, bug)
            answered = any(e.kind == "released" for e in self._events)
            if cmd.kind == ArmCommandKind.RELEASE and not answered:
                self.emit("released", cmd.id, reason="command", phase=str(self._phase))
            return self.drain()

    def summary(self) -> dict[str, Scalar]:
        """For the service's status: what the arms are doing and why."""
        out: dict[str, Scalar] = {"phase": str(self._phase), "feedback": self.feedback.fresh}
        if self.fault_reason:
            out["fault"] = self.fault_reason
        if self.gestures.fixed is not None:
            out["gesture"] = self.gestures.fixed.track.name
        if self.gestures.squeeze is not None:
            out["squeezing"] = True
        if self.estop_latched:
            out["estop"] = f"latched ({self.estop_by or 'unknown'}): an operator must reset"
        return out

    def step(self, now: float, feedback: Feedback | None) -> Output:
        """One control period: safety rules first, then progress, then the velocity command."""
        try:
            return self._step(now, feedback)
        except ImpossibleTransitionError as bug:
            self._impossible(now, bug)
            return self._silent_output()

    def _step(self, now: float, feedback: Feedback | None) -> Output:
        dt = self._dt(now)
        supervision.take_feedback(self, now, feedback)
        if self._phase == ArmPhase.FAULT or self.motion.ref is None:
            return self._silent_output()
        if not self.feedback.fresh:
            return self._idle_output()
        self.release.note(now, self.feedback.torques)
        if self._phase == ArmPhase.STOPPED and not self.motion.waypoints:
            return self._idle_output()
        if phases.torque_guarded(self._phase):
            supervision.guard(self, now)
        if self._phase == ArmPhase.CLOSING:
            closing.step(self, now)
        self._gestures(now)
        self.motion.ref.step(dt)
        self._arrivals(now)
        out = self._drive(now)
        if supervision.tracking_lost(self, now, out):
            return self._silent_output()
        return out

    def _dt(self, now: float) -> float:
        period = 1.0 / self.s.rate_hz
        last, self._last_step_s = self._last_step_s, now
        return period if last is None else min(max(now - last, 0.0), 3 * period)

    # ----------------------------------------------------------------------- phase changes
    def enter(self, new: ArmPhase) -> None:
        """Change phase; one the transition table does not allow raises (a bug)."""
        if not phases.allowed(self._phase, new):
            raise ImpossibleTransitionError(self._phase, new)
        self._phase = new

    def fault(self, now: float, why: str) -> None:
        """Nothing can be trusted: a fault, which sends nothing (the driver then opens)."""
        self.feedback.last_bad_s = now
        if self._phase == ArmPhase.FAULT:
            return
        was_holding = self._phase in phases.HOLDING
        self.clear_motion()
        self._phase = ArmPhase.FAULT
        self.fault_reason = why
        self.feedback.off_track_since = None
        self.emit(
            "fault", self.hug.embrace_id if was_holding else self.motion.command_id, reason=why
        )

    def _impossible(self, now: float, bug: ImpossibleTransitionError) -> None:
        log.error("controller bug: %s; faulting, so that the arms open", bug)
        self.fault(now, str(bug))

    # -------------------------------------------------------------------------- outputs
    def emit(self, kind: str, command_id: str, **detail: Scalar) -> None:
        self._events.append(Event(kind, command_id, dict(detail)))

    def drain(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    def requeue(self, events: list[Event]) -> None:
        """Put events taken for an output that is not sent back in front of the queue."""
        self._events = events + self._events

    def _silent_output(self) -> Output:
        return Output(np.zeros(SHAPE), self._phase, self.drain(), None, send=False)

    def _idle_output(self) -> Output:
        fb, ref = self.feedback, self.motion.ref
        if ref is not None and fb.measured is not None and fb.fresh:
            ref.reset(fb.measured)
        return Output(np.zeros(SHAPE), self._phase, self.drain(), None)

    def _drive(self, now: float) -> Output:
        ref, measured = self.motion.ref, self.feedback.measured
        assert ref is not None and measured is not None
        offset, offset_v, _ = gestures.total(self.gestures.tracks(), now)
        reference = ref.p + offset
        error = joint_delta(reference, measured)
        velocity = ref.v + offset_v + self.s.position_gain * error
        velocity = np.clip(velocity, -VELOCITY_LIMITS, VELOCITY_LIMITS)
        return Output(velocity, self._phase, self.drain(), reference)

    # ------------------------------------------------------------------------------ moves
    def reference(self) -> JerkLimitedReference:
        assert self.motion.ref is not None
        return self.motion.ref

    def measured(self) -> Pose:
        assert self.feedback.measured is not None
        return self.feedback.measured

    def head_for(self, target: Pose, speed_dps: float | None = None) -> None:
        """Go to ``target``; joints stopped on the body (or held short of the other arm) stay
        where they stopped."""
        ref, held = self.reference(), self.motion.on_body | self.motion.paused
        goal = target.copy()
        goal[held] = ref.target[held]
        ref.go(goal, np.full(SHAPE, speed_dps or self.s.cruise_dps))

    def plan(self, phase: ArmPhase, command_id: str, waypoints: list[Pose]) -> None:
        self.enter(phase)
        self.motion.command_id = command_id
        self.motion.waypoints = [w.copy() for w in waypoints]
        self.head_for(self.motion.waypoints[0])

    def cruise(self) -> None:
        """Plain accelerations for the next move (releases use their own)."""
        ref = self.reference()
        ref.accel, ref.jerk = self.s.accel_dps2, self.s.jerk_dps3

    def clear_motion(self) -> None:
        self.motion.clear()
        self.gestures.clear()
        self.contact.clear()
        self.release.clear()

    def let_go(self, now: float, reason: str, extra: Mapping[str, Scalar]) -> None:
        """Let go at once: from where the arms are, open outward, then go to rest."""
        self.open_from_here(now, ArmPhase.RELEASING)
        self.emit("released", self.hug.embrace_id, reason=reason, **extra)

    def stop_and_open(self, now: float) -> None:
        """The emergency stop's way out: every joint stops its own move where it is, and the
        arms open from there at once, exactly as a release opens, then stand still, open, in
        ``stopped`` (no rest: that waits for an operator's reset)."""
        self.open_from_here(now, ArmPhase.STOPPED, to_rest=False)

    def open_from_here(self, now: float, phase: ArmPhase, to_rest: bool = True) -> None:
        """Drop every move and gesture and open outward from the measured pose with the
        release's acceleration: first the joints that press on the person, each on its own at
        the JACO's top speed (``poses.clearing_pose``), then the hug request at the arms' lift
        (and on to rest with ``to_rest``) at cruise speed."""
        ref, measured = self.reference(), self.measured()
        self._fold_gestures(now)
        ref.reset(measured)
        ref.accel, ref.jerk = self.s.release_accel_dps2, self.s.release_jerk_dps3
        self.clear_motion()
        self.enter(phase)
        waypoints = poses.opening_waypoints(measured)
        if not to_rest:
            waypoints = [] if is_open(measured) else waypoints[:2]
        self.motion.waypoints = waypoints
        if len(waypoints) > 1:
            ref.go(waypoints[0], VELOCITY_LIMITS, synchronise=False)
        elif waypoints:
            self.head_for(waypoints[0])

    def _fold_gestures(self, now: float) -> None:
        """Make the running gestures part of the reference, so dropping them is smooth."""
        ref = self.reference()
        p, v, a = gestures.total(self.gestures.tracks(), now)
        ref.p, ref.v, ref.a = ref.p + p, ref.v + v, ref.a + a
        for running in self.gestures.running():
            self._gesture_finished(running.track, running.command_id, now, interrupted=True)
        self.gestures.clear()

    # ---------------------------------------------------------------------------- progress
    def _gestures(self, now: float) -> None:
        g = self.gestures
        if g.fixed is not None and g.fixed.track.finished(now):
            done, g.fixed = g.fixed, None
            self._gesture_finished(done.track, done.command_id, now, interrupted=False)
        if g.squeeze is not None and g.squeeze.track.finished(now):
            done, g.squeeze = g.squeeze, None
            self.release.squeeze_ended()
            self._gesture_finished(done.track, done.command_id, now, interrupted=False)
        if self._phase in phases.HUGGING:
            self.enter(g.phase())

    def _gesture_finished(
        self, track: gestures.OffsetTrack, command_id: str, now: float, interrupted: bool
    ) -> None:
        self.emit(
            "gesture_finished",
            command_id,
            gesture=track.name,
            modal=track.modal,
            duration_s=round(now - track.started_s, 3),
            interrupted=interrupted,
        )

    def _arrivals(self, now: float) -> None:
        ref, m = self.reference(), self.motion
        if self._phase not in phases.TRAVELLING or not m.waypoints:
            return
        last = len(m.waypoints) == 1
        if not last and ref.near(BLEND_DEG, np.ones(SHAPE, dtype=bool)):
            m.waypoints.pop(0)
            self.head_for(m.waypoints[0])
            return
        if not (last and ref.settled()):
            return
        m.waypoints = []
        if self._phase == ArmPhase.INVITING:
            self.emit("invite_reached", m.command_id)
            return
        if self._phase == ArmPhase.STOPPED:
            return
        self.cruise()
        self.enter(ArmPhase.REST)
        self.emit("at_rest", m.command_id)
