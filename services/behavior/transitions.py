"""The hug state machine of HuggieBot 3.0 (paper §06, Fig. robot_state_diagram) as a pure function.

``step(state, event) -> (state, commands)``: no bus, no clock, no threads. Time comes only from
``event.t`` (message time, seconds), so a replay at any speed gives the same decisions.

    IDLE --user in personal space, all services ready--> INVITING   (arms up, "Can I have a hug?")
    INVITING --user walks into reach (v3.0: starts approaching)--> CLOSING (embrace, mean height)
    CLOSING --user stops, turns away, is replaced before contact--> INVITING (arms back)
    CLOSING --arms closed--> EMBRACED --ContactOn with baseline--> HUGGING
    HUGGING --rub/pat (or squeeze answered by rub/pat)--> ROBOT_GESTURE --2.5 s--> HUGGING
    HUGGING --squeeze answered by squeeze--> SQUEEZING --hold detected--> HUGGING
    HUGGING --1.5 s of hold--> proactive gesture (ROBOT_GESTURE) or nothing (drawn hold)
    any --contact off (held through a short re-grip) / arms let go (torque)--> release at once
    RELEASING --arms released / at rest--> IDLE, which invites again only once the user has left
    RELEASING --no answer within release_ack_timeout_s--> FAULT (release re-sent meanwhile)
    any --needed service lost / arm fault--> FAULT (release sent) --cause gone--> IDLE (rest sent)
    any --the arms' e-stop latched (stopped)--> STOPPED --an operator's reset--> IDLE (nothing sent)

In STOPPED behavior never sends a command that could move the arms, rest included: only the
operator's reset (on arms/operator, to the arms) ends an emergency stop, and behavior leaves
STOPPED when the arms report it (``_while_stopped``).

This module holds the step and the rules of the approach, the contact and the arms' reports;
the others are each in their own module: ``timers`` (what expires), ``release`` (letting go and
the fault state), ``gestures`` (Eq. 3 answers), ``wizard_rules`` (the operator's requests).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Final

from common.messages import ArmCommandKind
from services.behavior import approach
from services.behavior.eq3 import ResponseModel
from services.behavior.events import (
    ArmsReport,
    ContactOff,
    ContactOn,
    Event,
    GestureDetected,
    HeartbeatSeen,
    ServiceLost,
    ServicesReady,
    StaleInput,
    StatusSeen,
    Tick,
    UserGone,
    UserSeen,
    WizardTrigger,
)
from services.behavior.gestures import on_gesture
from services.behavior.memory import (
    HugMemory,
    Out,
    clear_hug,
    goto,
    initial_state,
    silent_services,
)
from services.behavior.outputs import Answer, Command, MoveArms, Say
from services.behavior.phases import HOLDING, IN_HUG, Phase
from services.behavior.release import (
    end_invite,
    enter_fault,
    no_pending_release,
    on_tick,
    opened,
    pending_release,
    release_now,
)
from services.behavior.rules import HugRules
from services.behavior.timers import advance
from services.behavior.wizard_rules import on_wizard

ESTOP_REFUSAL: Final = "emergency stop"
"""How the arms' refusals begin while their e-stop is latched (services/arms/commands.py)."""
ARMS_SERVICE: Final = "arms"
"""The service that sends the ArmEvents; losing it forgets its arm fault (a new one reports its
own), so a restarted arms process that starts at rest cannot hold FAULT forever."""


def step(state: HugMemory, event: Event) -> tuple[HugMemory, tuple[Command, ...]]:
    """Advance the timers to ``event.t``, then handle the event."""
    state = _note_input(state, event)
    if state.phase is Phase.STOPPED:
        state, out = _while_stopped(state, event)
        return state, tuple(out)
    state, timed = advance(state, event.t)
    state, handled = _dispatch(state, event)
    return state, (*timed, *handled)


def _dispatch(state: HugMemory, event: Event) -> Out:
    match event:
        case ServicesReady(t=t):
            return _on_ready(state, t)
        case ServiceLost(t=t, name=name):
            state = replace(state, ready=False, arms_ok=state.arms_ok or name == ARMS_SERVICE)
            return enter_fault(state, t, f"service_lost:{name}")
        case UserSeen():
            return _on_user(state, event)
        case UserGone(t=t):
            return _on_user(state, UserSeen(t=t, present=False))
        case ContactOn(t=t, has_baseline=has_baseline):
            return _on_contact_on(state, t, has_baseline)
        case ContactOff(t=t):
            return _on_contact_off(state, t)
        case GestureDetected(t=t, label=label):
            return on_gesture(state, t, label)
        case ArmsReport():
            return _on_arms(state, event)
        case StaleInput(t=t, which=which):
            return _on_stale(state, t, which)
        case WizardTrigger():
            return on_wizard(state, event)
        case Tick(t=t):
            return on_tick(state, t)
        case StatusSeen() | HeartbeatSeen():
            return state, []  # noted before the timers ran (_note_input)


def _note_input(state: HugMemory, event: Event) -> HugMemory:
    """A perception message during a hug proves perception (and the chest behind it) alive;
    a status proves its service's worker alive, at the status's own time."""
    if isinstance(event, StatusSeen):
        return _note_status(state, event)
    if isinstance(event, HeartbeatSeen):
        seen = dict(state.heartbeat_seen)
        seen[event.service] = event.t
        return replace(state, heartbeat_seen=tuple(sorted(seen.items())))
    if state.phase in IN_HUG and isinstance(event, GestureDetected | ContactOn | ContactOff):
        return replace(state, last_input_t=event.t)
    return state


def _note_status(state: HugMemory, ev: StatusSeen) -> HugMemory:
    if ev.service not in state.settings.hold_needs:
        return state
    seen = dict(state.status_seen)
    seen[ev.service] = ev.t  # the latest one, not the largest t: one bad stamp cannot linger
    return replace(state, status_seen=tuple(sorted(seen.items())))


# -------------------------------------------------------------------- services and the user


def _on_ready(state: HugMemory, t: float) -> Out:
    """Readiness is a flag; FAULT is left on a Tick (``release.on_tick``), never here."""
    return _maybe_invite(replace(state, ready=True), t)


def _on_user(state: HugMemory, ev: UserSeen) -> Out:
    changed = ev.present and ev.track_id != state.track_id
    if changed and _someone_else_while_user_at_chest(state, ev):
        return replace(state, lost_at_chest=True), []
    in_space = ev.present and ev.in_personal_space
    rising = ev.present and ev.approaching and not state.user_approaching
    state = replace(
        _note_height(state, ev, changed),
        user_in_space=in_space,
        user_approaching=ev.present and ev.approaching,
        await_user_leave=state.await_user_leave and in_space,
        track_id=ev.track_id if ev.present else state.track_id,
        lost_at_chest=state.lost_at_chest and not ev.present,
    )
    if state.phase is Phase.IDLE:
        state, cmds = _maybe_invite(state, ev.t)
        return _walk(state, ev, changed=True), cmds
    if state.phase is Phase.INVITING:
        if not ev.present and state.settings.end_invite_on_user_gone:
            return end_invite(state, ev.t, "user_gone")
        if not state.settings.consent_rules:
            return _embrace(state, ev.t, "user_approaching") if rising else (state, [])
        state = _walk(state, ev, changed)
        if (
            ev.present
            and state.approach is not None
            and approach.accepts(state.approach, state.settings)
        ):
            return _embrace(state, ev.t, "user_walked_in")
        return state, []
    if state.phase is Phase.CLOSING and state.settings.consent_rules and not state.contact:
        return _closing_on(state, ev, changed)
    return state, []


def _someone_else_while_user_at_chest(state: HugMemory, ev: UserSeen) -> bool:
    """While closing on a user who reached the chest (seen inside ``arrived_m``, or lost
    from view as they came in: ``lost_at_chest``), a new track is someone else in the room
    (a passer-by behind them) or the user found again under a new id, never a reason to
    stop: what the arms close on is whoever stands at the chest, and the closing timeout
    still holds. So is a new track behind a user still walking in inside reach (farther
    than their last distance by ``retreat_m``): a short visitor leaves the image about
    0.9 m away, and vision may go from them straight to a passer-by behind them without
    reporting them gone. Any other new track stops the embrace (``user_changed``)."""
    s = state.settings
    if state.phase is not Phase.CLOSING or not s.consent_rules or state.contact:
        return False
    if state.lost_at_chest or approach.at_chest(state.approach, s):
        return True
    walk = state.approach
    return (
        walk is not None
        and approach.arrived(walk, ev.t, s)
        and ev.distance_m is not None
        and ev.distance_m >= walk.last_m + s.retreat_m
    )


def _walk(state: HugMemory, ev: UserSeen, changed: bool) -> HugMemory:
    """The attended track's walk, with this observation (a new track starts a new walk)."""
    if not (ev.present and ev.distance_m is not None and math.isfinite(ev.distance_m)):
        return state
    if state.phase not in (Phase.INVITING, Phase.CLOSING):
        return replace(state, approach=None)
    before = None if changed else state.approach
    return replace(state, approach=approach.observe(before, ev.t, ev.distance_m, state.settings))


def _closing_on(state: HugMemory, ev: UserSeen, changed: bool) -> Out:
    """Before contact, a user who is gone, replaced, stopping or turning away is not closed on:
    the arms go back to the invitation (or to rest when the user left)."""
    s = state.settings
    if not ev.present:
        if state.lost_at_chest or approach.arrived(state.approach, ev.t, s):
            return replace(state, lost_at_chest=True), []  # at the chest, too close to see
        if s.end_invite_on_user_gone:
            return end_invite(state, ev.t, "user_gone")
        return _back_off(state, ev.t, "user_gone")
    if changed:
        return _back_off(_walk(state, ev, changed), ev.t, "user_changed")
    d, walk = ev.distance_m, state.approach
    if d is None or not math.isfinite(d) or walk is None:
        return _walk(state, ev, changed), []
    why = approach.hesitation(walk, ev.t, d, s)
    state = _walk(state, ev, changed)
    if why is not None:
        return _back_off(state, ev.t, why)
    return state, []


def _back_off(state: HugMemory, t: float, reason: str) -> Out:
    """Arms back to the invitation pose, the question still open (the arms take ``invite``
    while closing; what they already closed opens)."""
    state, changed = goto(state, Phase.INVITING, t, reason)
    return state, [MoveArms(t, ArmCommandKind.INVITE, {"reason": reason}), *changed]


def _note_height(state: HugMemory, ev: UserSeen, changed: bool) -> HugMemory:
    """Keep the last few height estimates before the embrace (Eq. 1 is noisy: average 5),
    with the consent rules only the attended track's own: a new track starts afresh."""
    if state.phase not in (Phase.IDLE, Phase.INVITING):
        return state
    if not ev.present:
        return replace(state, heights=())
    if changed and state.settings.consent_rules:
        state = replace(state, heights=())
    if ev.height_m is None or not math.isfinite(ev.height_m):
        return state
    keep = state.settings.height_samples
    return replace(state, heights=(*state.heights, ev.height_m)[-keep:])


def _maybe_invite(state: HugMemory, t: float) -> Out:
    if not (
        state.phase is Phase.IDLE
        and state.ready
        and state.user_in_space
        and not state.await_user_leave
        and not silent_services(state, t)
    ):
        return state, []
    # v3.0: consent is the user starting to walk in after the question, not walking in
    # already (a rising edge). The consent rules judge the walk instead (``approach``).
    state = replace(state, user_approaching=True, approach=None)
    state, changed = goto(state, Phase.INVITING, t, "user_in_personal_space")
    invite = MoveArms(t, ArmCommandKind.INVITE)
    return state, [invite, Say(t, state.settings.invite_text), *changed]


def _embrace(state: HugMemory, t: float, reason: str) -> Out:
    height = sum(state.heights) / len(state.heights) if state.heights else None
    state, changed = goto(state, Phase.CLOSING, t, reason)
    return state, [MoveArms(t, ArmCommandKind.EMBRACE, {"height_m": height}), *changed]


# ---------------------------------------------------------------------------------- contact


def _on_contact_on(state: HugMemory, t: float, has_baseline: bool) -> Out:
    state = replace(
        state, contact=True, contact_off_since=None, baseline=state.baseline or has_baseline
    )
    if state.phase is Phase.EMBRACED and state.baseline:
        return _start_hug(state, t)
    return state, []


def _on_contact_off(state: HugMemory, t: float) -> Out:
    state = replace(state, contact=False)
    if state.phase in HOLDING and state.settings.regrip_guard_s > 0:
        # Maybe a re-grip: release only if the hands stay off for the guard time.
        if state.contact_off_since is None:
            state = replace(state, contact_off_since=t)
        return state, []
    return release_now(state, t, "contact_off")


def _start_hug(state: HugMemory, t: float) -> Out:
    state = replace(state, last_input_t=t, hold_since=None, ignore_until=None, gesture=None)
    return goto(state, Phase.HUGGING, t, "baseline_taken")


def _on_stale(state: HugMemory, t: float, which: str) -> Out:
    if state.phase in HOLDING:
        return release_now(state, t, f"stale:{which}")
    return state, []


# ----------------------------------------------------------------------- the arms' reports


def _on_arms(state: HugMemory, ev: ArmsReport) -> Out:
    t = ev.t
    match ev.kind:
        case "stopped":
            return _stopped(state, t)
        case "refused" if str(ev.detail.get("reason", "")).startswith(ESTOP_REFUSAL):
            return _stopped(state, t)  # a latch from before this process started
        case "released" if ev.detail.get("reason") == "estop":
            return state, []  # "stopped" follows: no release echoed into a stopped robot
        case "released":
            return _arms_released(state, t, str(ev.detail.get("reason", "arm")))
        case "at_rest":
            return _at_rest(replace(state, arms_ok=True), t)
        case "fault":
            return _arm_fault(replace(state, arms_ok=False), t)
        case "refused":
            return _arm_refused(state, t)
        case "closed" if state.phase is Phase.CLOSING:
            if state.baseline:
                return _start_hug(state, t)
            return goto(state, Phase.EMBRACED, t, "arms_closed")
        case "closed" if state.phase is Phase.INVITING:
            # The arms closed before our way back reached them: around nobody we chose.
            return release_now(state, t, "closed_after_back_off")
        case _:
            return state, []


def _arms_released(state: HugMemory, t: float, reason: str) -> Out:
    """The arms report they are open. Unless this confirms our own release, echo a release
    command so every part agrees the hug is over (the arms answer a release with 'command')."""
    if reason == "command" and state.phase in (Phase.IDLE, Phase.FAULT, Phase.INVITING):
        return state, []  # a late answer to an earlier release: nothing is held
    own = reason == "command" and state.phase is Phase.RELEASING
    echo = MoveArms(t, ArmCommandKind.RELEASE, {"reason": reason})
    cmds: list[Command] = [] if own else [echo]
    if state.phase in (Phase.IDLE, Phase.FAULT):
        return state, cmds
    return opened(state, t, f"released:{reason}", cmds)


def _at_rest(state: HugMemory, t: float) -> Out:
    if state.phase is Phase.RELEASING:
        return opened(state, t, "arms_at_rest", [])
    if state.phase is Phase.FAULT:
        return no_pending_release(state), []  # open and down: no more retries needed
    return state, []


def _arm_fault(state: HugMemory, t: float) -> Out:
    """An arm fault; already in FAULT, release again until the arms report at_rest (a
    faulted arm parks until it gets a release or a rest)."""
    if state.phase is not Phase.FAULT:
        return enter_fault(state, t, "arm_fault")
    if state.release_sent is not None:
        return state, []
    state = pending_release(state, t, "arm_fault")
    return state, [MoveArms(t, ArmCommandKind.RELEASE, {"reason": "arm_fault"})]


def _arm_refused(state: HugMemory, t: float) -> Out:
    if state.phase is Phase.INVITING:
        return end_invite(state, t, "arm_refused")
    if state.phase in (Phase.CLOSING, Phase.EMBRACED):
        return release_now(state, t, "arm_refused")
    return state, []


def _stopped(state: HugMemory, t: float) -> Out:
    """The arms latched an emergency stop (and are opening by themselves): forget the hug,
    send nothing, wait for an operator's reset."""
    state = replace(no_pending_release(clear_hug(state)), await_user_leave=True)
    return goto(state, Phase.STOPPED, t, "estop")


def _while_stopped(state: HugMemory, event: Event) -> Out:
    """STOPPED: no timer runs and nothing is sent but what an operator asks of the face or
    console (a release, which only opens); the arms' ``reset`` ends it."""
    t = event.t
    match event:
        case ArmsReport(kind="reset"):
            state = replace(state, arms_ok=True, await_user_leave=True)
            return goto(state, Phase.IDLE, t, "estop_reset")
        case WizardTrigger(action="release"):
            note = "emergency stop: the arms are open and stay so until an operator resets them"
            release = MoveArms(t, ArmCommandKind.RELEASE, {"reason": "wizard"})
            return state, [release, Answer(t, "release", True, note)]
        case WizardTrigger(action=action):
            return state, [Answer(t, action, False, "emergency stop: an operator must reset")]
        case _:
            return state, []


# -------------------------------------------------------------------------- a stateful holder


class Behavior:
    """Holds the current state for a shell: ``commands = behavior.handle(event)``. Still no I/O."""

    def __init__(
        self,
        model: ResponseModel,
        settings: HugRules | None = None,
        seed: int = 0,
        t: float = 0.0,
    ) -> None:
        self.state = initial_state(model, settings, seed, t)

    def handle(self, event: Event) -> tuple[Command, ...]:
        self.state, commands = step(self.state, event)
        return commands
