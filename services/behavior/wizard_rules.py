"""Wizard-of-Oz mode in the core: an operator's request, carried out or refused (the
elicitation study's setup; ``wizard.py`` is the operator's console that sends them).

With ``HugRules.wizard`` gestures are still received but never answered by a draw; an
operator's WizardTrigger asks for the response instead, under the same safety rules (releases,
re-grip guard, staleness, faults are unchanged). Every request is answered with one Answer:
carried out, or refused with the reason. An operator's release is carried out in any mode
(autonomous too) and is never refused: when nothing is held the answer says so.
"""

from __future__ import annotations

from dataclasses import replace

from common.messages import ArmCommandKind
from services.behavior import eq3
from services.behavior.eq3 import SQUEEZE, Gesture
from services.behavior.events import WizardAction, WizardTrigger
from services.behavior.gestures import start_discrete
from services.behavior.memory import HugMemory, Out, goto
from services.behavior.outputs import Answer, Decision, MoveArms
from services.behavior.phases import HOLDING, IN_HUG, Phase
from services.behavior.release import end_invite, release_now


def on_wizard(state: HugMemory, ev: WizardTrigger) -> Out:
    """Carry out an operator's request if it is safe now; otherwise say why not. A release is
    taken in any mode: the operator can always let the person go."""
    state, out = _wizard_outcome(state, ev)
    if not any(isinstance(c, Answer) for c in out):
        out = [*out, Answer(ev.t, ev.action, True)]
    return state, out


def _refuse(t: float, action: WizardAction, reason: str) -> Answer:
    return Answer(t, action, False, reason)


def _wizard_outcome(state: HugMemory, ev: WizardTrigger) -> Out:
    t, action = ev.t, ev.action
    if action == "release":
        return _wizard_release(state, t)
    if not state.settings.wizard:
        return state, [_refuse(t, action, "wizard mode is off")]
    if action == "squeeze_stop":  # letting go of a squeeze is always safe
        return _wizard_squeeze_stop(state, t)
    if state.phase not in IN_HUG:
        return state, [_refuse(t, action, f"not in a hug (state {state.phase})")]
    if state.contact_off_since is not None:
        return state, [_refuse(t, action, "the hands are off the back (maybe a re-grip)")]
    if state.ignore_until is not None:
        left = state.ignore_until - t
        return state, [_refuse(t, action, f"a gesture is running for {left:.1f} s more")]
    if action == "squeeze_start":
        return _wizard_squeeze_start(state, t)
    if action == SQUEEZE and state.phase is Phase.SQUEEZING:
        return state, [_refuse(t, action, "already squeezing")]
    chosen: Gesture = "rub" if action == "rub" else "pat" if action == "pat" else SQUEEZE
    state, decision = _wizard_decision(state, t, chosen)
    return start_discrete(state, t, decision)


def _wizard_decision(state: HugMemory, t: float, chosen: Gesture) -> tuple[HugMemory, Decision]:
    """The operator's choice as a decision record: all the mass on ``chosen``, draw 0, so the
    record replays like any other (``eq3.choose(probabilities, draw) == chosen``)."""
    probs: dict[Gesture, float] = {g: float(g == chosen) for g in eq3.GESTURES}
    decision = Decision(t, state.last_action, probs, 0.0, chosen, (), "wizard", state.draws)
    return replace(state, draws=state.draws + 1), decision


def _wizard_release(state: HugMemory, t: float) -> Out:
    """Always carried out: an invitation ends, anything else gets the arms' release (which
    ``release_now`` sends in every phase, so arms believed open are told again)."""
    if state.phase is Phase.INVITING:
        return end_invite(state, t, "wizard")
    held = state.phase in HOLDING or state.phase is Phase.RELEASING
    note = "" if held else f"nothing was held (state {state.phase}); the arms are told to open"
    state, out = release_now(state, t, "wizard")
    return state, [*out, Answer(t, "release", True, note)]


def _wizard_squeeze_start(state: HugMemory, t: float) -> Out:
    if state.phase is Phase.SQUEEZING:
        return state, [_refuse(t, "squeeze_start", "already squeezing")]
    state, decision = _wizard_decision(state, t, SQUEEZE)
    state, changed = goto(state, Phase.SQUEEZING, t, "wizard:squeeze_start")
    return state, [decision, MoveArms(t, ArmCommandKind.SQUEEZE_START), *changed]


def _wizard_squeeze_stop(state: HugMemory, t: float) -> Out:
    if state.phase is not Phase.SQUEEZING:
        return state, [_refuse(t, "squeeze_stop", "not squeezing")]
    state, changed = goto(state, Phase.HUGGING, t, "wizard:squeeze_stop")
    return state, [MoveArms(t, ArmCommandKind.SQUEEZE_STOP), *changed]
