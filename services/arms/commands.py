"""What each ArmCommand does: the phase rules that refuse a command out of turn
(``refusal``), then one handler per ``ArmCommandKind`` through ``HANDLERS``.

``release`` and ``estop`` are never refused: each is accepted in every phase and answered
``released`` at once, even when nothing holds anyone. An ``estop`` latches: until a ``reset``
every other command is refused (``refusal``); the arms' gate takes a reset only from an
operator on ``arms/operator`` (``admission``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from common.fields import Scalar
from common.messages import ArmCommandKind, ArmPhase
from services.arms import gestures, phases, poses
from services.arms.gestures import OffsetTrack
from services.arms.interface import Command, Event
from services.arms.limits import outside_limits, too_fast
from services.arms.state import Running

if TYPE_CHECKING:
    from services.arms.core import ArmController

Handler = Callable[["ArmController", Command, float], list[Event]]
PLAUSIBLE_HEIGHT_M = (0.5, 2.6)
NEVER_REFUSED = frozenset({ArmCommandKind.RELEASE, ArmCommandKind.ESTOP})
APPROACH = frozenset({ArmCommandKind.INVITE, ArmCommandKind.EMBRACE})
ON_A_HUG = frozenset({ArmCommandKind.GESTURE, ArmCommandKind.SQUEEZE_START})
ESTOP_LATCHED = "emergency stop: an operator must reset the arms (huggiebot operator reset)"


def carry_out(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """Refuse the command, or hand it to its handler."""
    why = refusal(c, cmd)
    if why is not None:
        return [refused(cmd, why)]
    return HANDLERS[ArmCommandKind(cmd.kind)](c, cmd, now)


def refusal(c: ArmController, cmd: Command) -> str | None:
    """Why a command cannot be carried out now, or None (phase rules only; the plans' own
    limit checks come in each handler)."""
    if cmd.kind in NEVER_REFUSED:
        return None
    if cmd.kind not in HANDLERS:
        return f"unknown command {cmd.kind!r}"
    if cmd.kind == ArmCommandKind.RESET:
        return None  # taken when nothing is latched too, so behavior hears it after a restart
    if c.estop_latched:
        return ESTOP_LATCHED
    phase = c.phase
    if phase == ArmPhase.FAULT or c.motion.ref is None:
        return f"fault ({c.fault_reason}): the arms open and rest by themselves once it clears"
    if not c.feedback.fresh:
        return "no joint feedback from the arm driver"
    if cmd.kind == ArmCommandKind.INVITE and phase == ArmPhase.CLOSING:
        return None  # the user changed their mind before contact: back to the invitation
    if cmd.kind in APPROACH and phase in phases.HOLDING:
        return f"holding a person ({phase}): release first"
    if cmd.kind in APPROACH and phase == ArmPhase.RELEASING and len(c.motion.waypoints) > 1:
        return "letting someone go: wait until the arms are open"
    if cmd.kind in ON_A_HUG and phase not in phases.HUGGING:
        return f"not embracing anyone (phase {phase})"
    return None


def refused(cmd: Command, why: str) -> Event:
    return Event("refused", cmd.id, {"command": cmd.kind, "reason": why})


def _accept(c: ArmController, cmd: Command, **detail: Scalar) -> None:
    c.emit("accepted", cmd.id, command=cmd.kind, **detail)


# -------------------------------------------------------------------------------- handlers
def estop(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """Stop every joint's move now and open at once, as a release does, then stay open and
    refuse every move until an operator's reset (docs/arms.md, "The emergency stop"). In a
    fault the driver is already opening them; recovery then opens into ``stopped``."""
    was = c.phase
    c.estop_latched = True
    c.estop_by = cmd.sender
    _accept(c, cmd)
    c.emit("released", c.hug.embrace_id or cmd.id, reason="estop", was=str(was))
    c.emit("stopped", cmd.id, by=cmd.sender, was=str(was))
    if c.phase == ArmPhase.FAULT or c.motion.ref is None or c.feedback.measured is None:
        c.clear_motion()
        return c.drain()
    c.stop_and_open(now)
    return c.drain()


def reset(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """An operator ends the emergency stop: the arms go to rest, and take commands again.
    Answered ``reset`` even with nothing latched (the arms restarted since the stop, say), so
    that behavior, which holds its own latch, hears the operator too."""
    latched, c.estop_latched = c.estop_latched, False
    _accept(c, cmd)
    c.emit("reset", cmd.id, by=cmd.sender, phase=str(c.phase), latched=latched)
    if c.phase == ArmPhase.STOPPED and c.feedback.fresh and c.feedback.measured is not None:
        c.clear_motion()
        c.reference().reset(c.measured())
        c.cruise()
        c.plan(ArmPhase.MOVING, cmd.id, poses.opening_waypoints(c.measured()))
    return c.drain()


def rest(c: ArmController, cmd: Command, now: float) -> list[Event]:
    if c.phase in phases.HOLDING:
        _accept(c, cmd)
        c.let_go(now, "command", {"by": "rest"})
        c.motion.command_id = cmd.id
        return c.drain()
    _accept(c, cmd)
    if c.phase == ArmPhase.REST:
        c.emit("at_rest", cmd.id)
        return c.drain()
    c.clear_motion()
    c.reference().reset(c.measured())
    c.cruise()
    c.plan(ArmPhase.MOVING, cmd.id, poses.opening_waypoints(c.measured()))
    return c.drain()


def invite(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """The invitation pose; while closing (before contact), back out to it from where the
    arms are, as an opening does."""
    _accept(c, cmd)
    if c.phase == ArmPhase.CLOSING:
        c.clear_motion()
        c.reference().reset(c.measured())
    if c.phase == ArmPhase.INVITING and not c.motion.waypoints:
        c.motion.command_id = cmd.id
        c.emit("invite_reached", cmd.id)
        return c.drain()
    c.cruise()
    c.plan(ArmPhase.INVITING, cmd.id, [poses.HUG_REQUEST])
    return c.drain()


def embrace(c: ArmController, cmd: Command, now: float) -> list[Event]:
    raw = cmd.params.get("height_m")
    if raw is None:
        height = c.s.default_height_m
    elif isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        return [refused(cmd, f"height_m {raw!r} is not a number")]
    elif not PLAUSIBLE_HEIGHT_M[0] <= raw <= PLAUSIBLE_HEIGHT_M[1]:
        lo, hi = PLAUSIBLE_HEIGHT_M
        return [refused(cmd, f"height_m {raw} is not a person's height ({lo}-{hi} m)")]
    else:
        height = float(raw)
    waypoints = poses.embrace_waypoints(height, c.s)
    if c.phase != ArmPhase.INVITING:
        waypoints.insert(0, poses.HUG_REQUEST)
    for w in waypoints:
        why = outside_limits(w, c.s.limit_margin_deg)
        if why is not None:
            return [refused(cmd, f"embrace: {why}")]
    c.clear_motion()
    c.hug.height_m = height
    c.hug.embrace_id = cmd.id
    c.hug.closing_since_s = now
    c.cruise()
    _accept(c, cmd, height_m=height, defaulted=raw is None)
    c.plan(ArmPhase.CLOSING, cmd.id, waypoints)
    return c.drain()


def gesture(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """A fixed gesture (rub, pat, squeeze) on the hug, layered on a held squeeze if any."""
    name = cmd.params.get("gesture")
    g = c.gestures
    if name not in gestures.GESTURE_NAMES:
        known = ", ".join(gestures.GESTURE_NAMES)
        return [refused(cmd, f"unknown gesture {name!r}; the arms know {known}")]
    if g.fixed is not None:
        return [refused(cmd, f"a {g.fixed.track.name} is still running")]
    if name == "squeeze" and g.squeeze is not None:
        return [refused(cmd, "already squeezing")]
    track = gestures.fixed(str(name), now, c.s.gesture_s)
    why = _check_track(c, track)
    if why is not None:
        return [refused(cmd, why)]
    g.fixed = Running(track, cmd.id)
    c.release.gesture_started(now, c.s.gesture_s, track)
    _accept(c, cmd, gesture=track.name)
    c.emit("gesture_started", cmd.id, gesture=track.name, duration_s=c.s.gesture_s)
    c.enter(g.phase())
    return c.drain()


def squeeze_start(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """The held squeeze: tighten, and hold until ``squeeze_stop``."""
    g = c.gestures
    if g.squeeze is not None and not g.squeeze.track.easing:
        return [refused(cmd, "already squeezing")]
    if g.fixed is not None and g.fixed.track.name == "squeeze":
        return [refused(cmd, "a fixed squeeze is still running")]
    track = gestures.held_squeeze(now, c.s.squeeze_ramp_s)
    why = _check_track(c, track, replacing_squeeze=True)
    if why is not None:
        return [refused(cmd, why)]
    if g.squeeze is not None:  # easing off an earlier squeeze: tighten again from there
        track.segments[0] = gestures.Segment(
            now, c.s.squeeze_ramp_s, g.squeeze.track.sample(now)[0], gestures.squeeze_offset()
        )
    g.squeeze = Running(track, cmd.id)
    c.release.squeeze_started(now, track)
    _accept(c, cmd, gesture="squeeze")
    c.emit("gesture_started", cmd.id, gesture="squeeze", modal=True)
    c.enter(g.phase())
    return c.drain()


def squeeze_stop(c: ArmController, cmd: Command, now: float) -> list[Event]:
    squeeze = c.gestures.squeeze
    if squeeze is None or squeeze.track.easing:
        return [refused(cmd, "not squeezing")]
    squeeze.track.ease_off(now, c.s.squeeze_ramp_s)
    _accept(c, cmd)
    return c.drain()


def release(c: ArmController, cmd: Command, now: float) -> list[Event]:
    """Accepted in every phase and always answered ``released``."""
    reason = cmd.params.get("reason")
    _accept(c, cmd)
    if c.phase in phases.HOLDING and c.feedback.fresh:
        c.let_go(now, "command", {"asked": str(reason)} if reason else {})
        c.motion.command_id = cmd.id
        return c.drain()
    c.emit("released", cmd.id, reason="command", holding=False, phase=str(c.phase))
    if (
        c.motion.ref is None
        or c.feedback.measured is None
        or c.phase == ArmPhase.FAULT
        or not c.feedback.fresh
    ):
        return c.drain()  # the driver opens on its own; recovery opens the rest
    if c.phase == ArmPhase.REST:
        c.emit("at_rest", cmd.id)
    elif c.phase == ArmPhase.INVITING:
        c.clear_motion()
        c.reference().reset(c.measured())
        c.plan(ArmPhase.RELEASING, cmd.id, poses.opening_waypoints(c.measured()))
    return c.drain()


HANDLERS: Mapping[ArmCommandKind, Handler] = {
    ArmCommandKind.REST: rest,
    ArmCommandKind.INVITE: invite,
    ArmCommandKind.EMBRACE: embrace,
    ArmCommandKind.GESTURE: gesture,
    ArmCommandKind.SQUEEZE_START: squeeze_start,
    ArmCommandKind.SQUEEZE_STOP: squeeze_stop,
    ArmCommandKind.RELEASE: release,
    ArmCommandKind.ESTOP: estop,
    ArmCommandKind.RESET: reset,
}
"""One handler per command kind (a unit test checks that none is missing)."""


def _check_track(
    c: ArmController, track: OffsetTrack, replacing_squeeze: bool = False
) -> str | None:
    """Whether a new gesture, on top of those running, stays inside the JACO's limits."""
    squeeze = c.gestures.squeeze
    others = [
        t
        for t in c.gestures.tracks()
        if not (replacing_squeeze and squeeze is not None and t is squeeze.track)
    ]
    lo, hi = gestures.extremes([*others, track])
    base = c.reference().p
    moving = (lo != 0) | (hi != 0)
    for bound in (base + lo, base + hi):
        why = outside_limits(bound, c.s.limit_margin_deg, only=moving)
        if why is not None:
            return f"{track.name}: {why}"
    peak = track.peak_speed()
    for other in others:
        peak = peak + other.peak_speed()
    return too_fast(peak, track.name)
