"""The hug state machine's public face: ``step(state, event) -> (state, commands)`` and the
values it takes and returns, gathered from the modules that define them. Pure: no bus, no
clock, no threads.

    rules.py        HugRules: timings, conveniences, safety rules (0 = a convenience off)
    phases.py       Phase, HOLDING, IN_HUG
    events.py       what the machine hears (ServicesReady … WizardTrigger)
    outputs.py      what it returns (MoveArms, Say, StateChanged, Decision, Answer)
    memory.py       HugMemory, the state value, and initial_state
    transitions.py  step, the diagram, and the approach, contact and arms rules
    timers.py       the expiry rules (re-grip, staleness, timeouts)
    release.py      letting go: releases re-sent until answered, the fault state
    gestures.py     the Eq. 3 answers to the user's gestures
    wizard_rules.py the operator's requests (Wizard-of-Oz)

The shell, the tests and the tools import from here (``from services.behavior import core``).
"""

from __future__ import annotations

from services.behavior.events import (
    WIZARD_ACTIONS,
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
    WizardAction,
    WizardTrigger,
)
from services.behavior.memory import HugMemory, initial_state, silent_services
from services.behavior.outputs import (
    Answer,
    Command,
    Decision,
    DecisionMode,
    MoveArms,
    Param,
    Say,
    StateChanged,
)
from services.behavior.phases import HOLDING, IN_HUG, Phase
from services.behavior.release import RELEASE_UNACKNOWLEDGED
from services.behavior.rules import INVITE_TEXT, HugRules
from services.behavior.transitions import ARMS_SERVICE, Behavior, step

__all__ = [
    "ARMS_SERVICE",
    "HOLDING",
    "INVITE_TEXT",
    "IN_HUG",
    "RELEASE_UNACKNOWLEDGED",
    "WIZARD_ACTIONS",
    "Answer",
    "ArmsReport",
    "Behavior",
    "Command",
    "ContactOff",
    "ContactOn",
    "Decision",
    "DecisionMode",
    "Event",
    "GestureDetected",
    "HeartbeatSeen",
    "HugMemory",
    "HugRules",
    "MoveArms",
    "Param",
    "Phase",
    "Say",
    "ServiceLost",
    "ServicesReady",
    "StaleInput",
    "StateChanged",
    "StatusSeen",
    "Tick",
    "UserGone",
    "UserSeen",
    "WizardAction",
    "WizardTrigger",
    "initial_state",
    "silent_services",
    "step",
]
