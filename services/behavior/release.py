"""How the hug state machine lets go: the release, sent in every phase and re-sent until the
arms answer, and the fault state, with its way out.

The safe state is arms open, so a release is never fire-and-forget: RELEASING re-sends it every
``release_retry_s`` until the arms answer (``released`` or ``at_rest``), and enters FAULT
(``release_unacknowledged``) if they stay silent for ``release_ack_timeout_s``; FAULT re-sends
it every ``fault_retry_s`` until the arms report ``at_rest``, and is left (sending ``rest``)
once every needed service is alive, no arm fault is outstanding and ``fault_hold_s`` has
passed. After a release or a fault the robot invites nobody until its personal space has been
seen empty.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

from common.messages import ArmCommandKind
from services.behavior.memory import HugMemory, Out, clear_hug, goto
from services.behavior.outputs import Command, MoveArms
from services.behavior.phases import Phase

RELEASE_UNACKNOWLEDGED: Final = "release_unacknowledged"
"""The FAULT reason when the arms never answered a release (the shell logs it at ERROR)."""

RELEASE, REST = ArmCommandKind.RELEASE, ArmCommandKind.REST


def release_now(state: HugMemory, t: float, reason: str) -> Out:
    """Open the arms now, whatever the robot is doing; idempotent in every phase. From a
    holding phase or an invitation it waits, re-sending, for the arms' answer (RELEASING)."""
    cmds: list[Command] = [MoveArms(t, RELEASE, {"reason": reason})]
    state = clear_hug(state)
    if state.phase is Phase.IDLE:
        return state, cmds
    if state.phase is Phase.RELEASING:
        return replace(state, release_sent=t), cmds
    if state.phase is Phase.FAULT:
        pending = state.release_sent is not None
        return replace(state, release_sent=t if pending else None), cmds
    state = pending_release(replace(state, await_user_leave=True), t, reason)
    state, changed = goto(state, Phase.RELEASING, t, reason)
    return state, cmds + changed


def enter_fault(state: HugMemory, t: float, reason: str) -> Out:
    """Safe stop: release, whatever the phase (the arms accept it in every phase, and it is
    idempotent), keep re-sending until the arms are at rest, and invite nobody who is still
    close. Left on a Tick once the cause is gone (:func:`on_tick`)."""
    if state.phase is Phase.FAULT:
        return state, []
    state = pending_release(replace(clear_hug(state), await_user_leave=True), t, reason)
    state, changed = goto(state, Phase.FAULT, t, reason)
    return state, [MoveArms(t, RELEASE, {"reason": reason}), *changed]


def end_invite(state: HugMemory, t: float, reason: str) -> Out:
    """Lower the invitation (arms to rest): nobody is held yet, so no release is needed."""
    state = replace(state, await_user_leave=True, heights=(), approach=None)
    state, changed = goto(state, Phase.IDLE, t, reason)
    return state, [MoveArms(t, REST, {"reason": reason}), *changed]


def opened(state: HugMemory, t: float, reason: str, cmds: list[Command]) -> Out:
    """The arms are open: the hug is over, back to IDLE until the user has left."""
    state = replace(no_pending_release(clear_hug(state)), await_user_leave=True)
    state, changed = goto(state, Phase.IDLE, t, reason)
    return state, cmds + changed


def on_tick(state: HugMemory, t: float) -> Out:
    """Time-driven retries and the way out of FAULT (message time: replays behave the same)."""
    s = state.settings
    if state.phase is Phase.RELEASING:
        if t >= state.since + s.release_ack_timeout_s:
            # Silent arms are as suspect as faulted ones: only at_rest ends this fault.
            return enter_fault(replace(state, arms_ok=False), t, RELEASE_UNACKNOWLEDGED)
        if state.release_sent is not None and t >= state.release_sent + s.release_retry_s:
            return resend_release(state, t)
    elif state.phase is Phase.FAULT:
        if state.ready and state.arms_ok and t >= state.since + s.fault_hold_s:
            state, changed = goto(no_pending_release(state), Phase.IDLE, t, "fault_cleared")
            return state, [MoveArms(t, REST, {"reason": "fault_cleared"}), *changed]
        if state.release_sent is not None and t >= state.release_sent + s.fault_retry_s:
            return resend_release(state, t)
    return state, []


def pending_release(state: HugMemory, t: float, reason: str) -> HugMemory:
    return replace(state, release_sent=t, release_retries=0, release_reason=reason)


def resend_release(state: HugMemory, t: float) -> Out:
    n = state.release_retries + 1
    cmd = MoveArms(t, RELEASE, {"reason": state.release_reason, "retry": n})
    return replace(state, release_sent=t, release_retries=n), [cmd]


def no_pending_release(state: HugMemory) -> HugMemory:
    return replace(state, release_sent=None, release_retries=0, release_reason="")
