"""The robot's answers to the user's gestures during a hug (paper §06, Eq. 3).

A rub or pat is answered by a drawn, fixed-length gesture, then detections are ignored for
``ignore_s`` (2.5 s) — no backlog. A squeeze is answered by a draw too: a squeeze drawn is held
(SQUEEZING) for as long as the user squeezes and stopped on hold; anything else drawn is a
fixed-length gesture. Rub or pat while squeezing is layered on the squeeze (squeeze excluded
from the draw). ``proactive_hold_s`` (1.5 s) of hold draws from the hold row (a drawn hold =
not this time). In Wizard-of-Oz mode nothing here draws: the operator answers
(``wizard_rules``).
"""

from __future__ import annotations

import random
from dataclasses import replace

from common.messages import ArmCommandKind
from services.behavior import eq3
from services.behavior.eq3 import HOLD, SQUEEZE, Gesture
from services.behavior.memory import HugMemory, Out, goto
from services.behavior.outputs import Command, Decision, DecisionMode, MoveArms
from services.behavior.phases import IN_HUG, Phase


def on_gesture(state: HugMemory, t: float, label: Gesture) -> Out:
    if state.phase not in IN_HUG or state.contact_off_since is not None:
        return state, []
    if label != state.last_action:
        state = replace(state, last_action=label)
    if state.settings.wizard:
        return state, []  # the operator answers (WizardTrigger), never a draw
    if state.ignore_until is not None:
        return state, []  # a discrete response is running: no backlog (paper: 2.5 s)
    if state.phase is Phase.SQUEEZING:
        return _while_squeezing(state, t, label)
    if label == HOLD:
        return _on_hold(state, t)
    state = replace(state, hold_since=None)
    if label == SQUEEZE:
        return _answer_squeeze(state, t)
    state, decision = decide(state, t, label, (), "discrete")
    return start_discrete(state, t, decision)


def decide(
    state: HugMemory,
    t: float,
    action: Gesture,
    exclude: tuple[Gesture, ...],
    mode: DecisionMode,
) -> tuple[HugMemory, Decision]:
    rng = random.Random(f"{state.seed}:{state.draws}")
    d = eq3.draw(state.model, action, rng, exclude)
    decision = Decision(t, action, d.probabilities, d.u, d.gesture, d.excluded, mode, state.draws)
    return replace(state, draws=state.draws + 1), decision


def start_discrete(state: HugMemory, t: float, decision: Decision) -> Out:
    """A fixed-length gesture (a drawn hold = keep still), then ignore detections a while."""
    cmds: list[Command] = [decision]
    if decision.chosen != HOLD:
        cmds.append(MoveArms(t, ArmCommandKind.GESTURE, {"gesture": decision.chosen}))
    state = replace(
        state,
        ignore_until=t + state.settings.ignore_s,
        gesture=decision.chosen,
        hold_since=None,
    )
    reason = f"{decision.mode}:{decision.trigger_action}->{decision.chosen}"
    if state.phase is Phase.HUGGING:
        state, changed = goto(state, Phase.ROBOT_GESTURE, t, reason)
        cmds += changed
    return state, cmds


def _answer_squeeze(state: HugMemory, t: float) -> Out:
    state, decision = decide(state, t, SQUEEZE, (), "modal")
    if decision.chosen != SQUEEZE:
        return start_discrete(state, t, decision)
    state, changed = goto(state, Phase.SQUEEZING, t, "modal:squeeze->squeeze")
    return state, [decision, MoveArms(t, ArmCommandKind.SQUEEZE_START), *changed]


def _while_squeezing(state: HugMemory, t: float, label: Gesture) -> Out:
    """Hold the squeeze while squeezes come; stop on hold; layer rub/pat answers on top."""
    if label == SQUEEZE:
        return state, []
    if label == HOLD:
        state = replace(state, hold_since=t)
        state, changed = goto(state, Phase.HUGGING, t, "user_stopped_squeezing")
        return state, [MoveArms(t, ArmCommandKind.SQUEEZE_STOP), *changed]
    state, decision = decide(state, t, label, (SQUEEZE,), "layered")
    return start_discrete(state, t, decision)


def _on_hold(state: HugMemory, t: float) -> Out:
    """Passive: after a run of hold detections, act proactively (a drawn hold = not this time)."""
    if state.hold_since is None:
        return replace(state, hold_since=t), []
    if t < state.hold_since + state.settings.proactive_hold_s:
        return state, []
    state, decision = decide(state, t, HOLD, (), "proactive")
    if decision.chosen == HOLD:
        return replace(state, hold_since=t), [decision]
    return start_discrete(state, t, decision)
