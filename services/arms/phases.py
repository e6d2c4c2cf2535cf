"""The arms' phases and which phase may follow which.

Every phase change the controller makes is checked against ``TRANSITIONS``; a change the table
does not allow is a bug in the controller, and the controller answers it as it answers any
state it cannot trust: a fault, which sends the driver nothing (so the driver opens the arms on
its own), and once feedback is good again the controller opens them and rests
(``core.ArmController.enter``).

    rest       -> inviting, closing, stopped, fault
    moving     -> rest, inviting, closing, stopped, fault
    inviting   -> moving, closing, releasing, stopped, fault
    closing    -> embraced, inviting, releasing, stopped, fault
    embraced   -> gesture, squeezing, releasing, stopped, fault
    gesture    -> embraced, squeezing, releasing, stopped, fault
    squeezing  -> embraced, gesture, releasing, stopped, fault
    releasing  -> rest, moving, inviting, closing, stopped, fault
    stopped    -> moving, fault
    fault      -> rest, releasing, stopped

Staying in a phase is always allowed. ``closing`` goes back to ``inviting`` when the user
changes their mind before contact (behavior's ``invite``). ``releasing`` goes on to inviting
or closing only on its last leg, once the arms are open (``commands.refusal``). ``stopped`` is
the latched emergency stop: it is left for ``moving`` (to rest) only by an operator's reset,
and a fault during it comes back to ``stopped``, not to rest.
"""

from __future__ import annotations

from collections.abc import Mapping

from common.messages import ArmPhase

REST, MOVING, INVITING = ArmPhase.REST, ArmPhase.MOVING, ArmPhase.INVITING
CLOSING, EMBRACED, GESTURE = ArmPhase.CLOSING, ArmPhase.EMBRACED, ArmPhase.GESTURE
SQUEEZING, RELEASING = ArmPhase.SQUEEZING, ArmPhase.RELEASING
STOPPED, FAULT = ArmPhase.STOPPED, ArmPhase.FAULT

HUGGING = frozenset({EMBRACED, GESTURE, SQUEEZING})
"""Closed around a person: gestures may run."""
HOLDING = HUGGING | {CLOSING}
"""The arms are around (or closing on) a person."""
TRAVELLING = frozenset({MOVING, INVITING, RELEASING, STOPPED})
"""Phases whose move ends when the reference reaches its last waypoint."""

_EVERYWHERE = frozenset({STOPPED, FAULT})
"""An e-stop and a fault are possible from every phase."""
_LET_GO = frozenset({RELEASING}) | _EVERYWHERE

TRANSITIONS: Mapping[ArmPhase, frozenset[ArmPhase]] = {
    REST: frozenset({INVITING, CLOSING}) | _EVERYWHERE,
    MOVING: frozenset({REST, INVITING, CLOSING}) | _EVERYWHERE,
    INVITING: frozenset({MOVING, CLOSING}) | _LET_GO,
    CLOSING: frozenset({EMBRACED, INVITING}) | _LET_GO,
    EMBRACED: frozenset({GESTURE, SQUEEZING}) | _LET_GO,
    GESTURE: frozenset({EMBRACED, SQUEEZING}) | _LET_GO,
    SQUEEZING: frozenset({EMBRACED, GESTURE}) | _LET_GO,
    RELEASING: frozenset({REST, MOVING, INVITING, CLOSING}) | _EVERYWHERE,
    STOPPED: frozenset({MOVING, FAULT}),
    FAULT: frozenset({REST, RELEASING, STOPPED}),
}


class ImpossibleTransitionError(RuntimeError):
    """The controller tried a phase change the table does not allow: a bug."""

    def __init__(self, old: ArmPhase, new: ArmPhase) -> None:
        super().__init__(f"impossible phase change {old} -> {new}")
        self.old, self.new = old, new


def allowed(old: ArmPhase, new: ArmPhase) -> bool:
    return new == old or new in TRANSITIONS[old]


def torque_guarded(phase: ArmPhase) -> bool:
    """Whether a single reading over the release threshold lets the person go in ``phase``:
    in every phase that touches a person, closing included (the e-stop's pause has its own
    check, ``supervision.after_estop``)."""
    return phase in HOLDING
