"""The expiry rules: what happens when a stretch of message time runs out.

Every event first advances these timers to its ``t`` (``transitions.step``), so they fire on
any event, normally a Tick, and through silence too — which is exactly when staleness must.

Staleness is judged here, from message times: during a hug every perception message (gesture
or contact) refreshes ``last_input_t``; finding it older than ``stale_after_s`` releases. Every
service's 1 Hz status (StatusSeen) and perception's heartbeat (HeartbeatSeen) is remembered
for the services in ``hold_needs``; in every holding phase (closing included) one of them
silent for too long releases, and an invitation is lowered.
"""

from __future__ import annotations

from dataclasses import replace

from services.behavior.memory import HugMemory, Out, goto, silent_services
from services.behavior.outputs import Command
from services.behavior.phases import HOLDING, IN_HUG, Phase
from services.behavior.release import end_invite, release_now


def advance(state: HugMemory, t: float) -> Out:
    out: list[Command] = []
    for rule in (
        _regrip_expiry,
        _stale_expiry,
        _status_expiry,
        _closing_expiry,
        _window_expiry,
        _invite_expiry,
        _contact_expiry,
    ):
        state, cmds = rule(state, t)
        out += cmds
    return state, out


def _regrip_expiry(state: HugMemory, t: float) -> Out:
    off = state.contact_off_since
    if off is not None and t >= off + state.settings.regrip_guard_s:
        return release_now(state, t, "contact_off")
    return state, []


def _stale_expiry(state: HugMemory, t: float) -> Out:
    limit, last = state.settings.stale_after_s, state.last_input_t
    if state.phase in IN_HUG and limit > 0 and last is not None and t > last + limit:
        return release_now(state, t, "stale:perception")
    return state, []


def _status_expiry(state: HugMemory, t: float) -> Out:
    """A needed service's status went silent: let go (or lower an invitation: nobody can be
    hugged safely now)."""
    if state.phase not in HOLDING and state.phase is not Phase.INVITING:
        return state, []
    silent = silent_services(state, t)
    if not silent:
        return state, []
    if state.phase is Phase.INVITING:
        return end_invite(state, t, f"stale:{silent[0]}")
    return release_now(state, t, f"stale:{silent[0]}")


def _closing_expiry(state: HugMemory, t: float) -> Out:
    if state.phase is Phase.CLOSING and t >= state.since + state.settings.closing_timeout_s:
        return release_now(state, t, "closing_timeout")
    return state, []


def _window_expiry(state: HugMemory, t: float) -> Out:
    """The ignore window after a discrete response closes; detections count again."""
    if state.ignore_until is None or t < state.ignore_until:
        return state, []
    state = replace(state, ignore_until=None, gesture=None, hold_since=None)
    if state.phase is Phase.ROBOT_GESTURE:
        return goto(state, Phase.HUGGING, t, "ignore_window_over")
    return state, []


def _invite_expiry(state: HugMemory, t: float) -> Out:
    limit = state.settings.invite_timeout_s
    if state.phase is Phase.INVITING and limit > 0 and t >= state.since + limit:
        return end_invite(state, t, "invite_timeout")
    return state, []


def _contact_expiry(state: HugMemory, t: float) -> Out:
    limit = state.settings.contact_timeout_s
    if state.phase is Phase.EMBRACED and limit > 0 and t >= state.since + limit:
        return release_now(state, t, "no_contact")
    return state, []
