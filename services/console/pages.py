"""Bus messages as the console page's JSON, and the operator's requests: pure, no I/O.

:class:`Requests` numbers the page's requests, turns them into WizardRequests and keeps each
until the behavior answers it (a WizardReply with its number); one not answered within
``answer_within_s`` is reported to the page as unanswered, so an operator is never left
wondering whether a button did anything.

:class:`ArmCommands` does the same for the emergency stop and its reset, which go to the arms
themselves (ArmCommands on arms/operator, answered by ArmEvents on arms/event with the
command's id), not through behavior.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

from common import access
from common import messages as msg

CHEST_BATCH_S: Final = 0.1
ANSWER_WITHIN_S: Final = 2.0
ARM_COMMANDS: Final = (msg.ArmCommandKind.ESTOP.value, msg.ArmCommandKind.RESET.value)
"""What the page may send the arms."""
FINAL_ANSWERS: Final = {"estop": "stopped", "reset": "reset"}
"""The arms' answer that carries each out (``refused`` ends either)."""
IN_FLIGHT: Final = 64
"""At most this many arms commands are remembered while their answers are awaited."""


def _probs(values: tuple[float, ...]) -> dict[str, float]:
    return {g: round(p, 4) for g, p in zip(msg.GESTURES, values, strict=True)}


def state_page(m: msg.BehaviorState) -> dict[str, Any]:
    return {"type": "state", "state": m.state, "reason": m.reason, "t": m.t}


def user_page(m: msg.UserObservation) -> dict[str, Any]:
    return {
        "type": "user",
        "present": m.present,
        "distance_m": m.distance_m,
        "height_m": m.height_m,
        "speed_mps": m.speed_mps,
        "approaching": m.approaching,
        "in_personal_space": m.in_personal_space,
        "track_id": m.track_id,
        "t": m.t,
    }


def contact_page(m: msg.ContactEvent) -> dict[str, Any]:
    return {"type": "contact", "on": m.on, "t": m.t}


def gesture_page(m: msg.GestureEstimate) -> dict[str, Any]:
    return {"type": "gesture", "label": m.label, "probabilities": _probs(m.probabilities), "t": m.t}


def decision_page(m: msg.BehaviorDecision) -> dict[str, Any]:
    return {
        "type": "decision",
        "index": m.index,
        "trigger": m.trigger,
        "mode": m.mode,
        "chosen": m.chosen,
        "probabilities": _probs(m.probabilities),
        "t": m.t,
    }


def reply_page(seq: int, action: str, accepted: bool, reason: str) -> dict[str, Any]:
    return {"type": "reply", "seq": seq, "action": action, "accepted": accepted, "reason": reason}


@dataclass
class ChestBatch:
    """Chest samples gathered for one page message (45 Hz would be too many messages)."""

    t: list[float] = field(default_factory=list)
    pressure_pa: list[float] = field(default_factory=list)
    mic: list[int] = field(default_factory=list)

    def add(self, m: msg.ChestSample) -> None:
        self.t.append(m.t)
        self.pressure_pa.append(round(m.pressure_pa, 1))
        self.mic.append(m.mic)

    def flush(self) -> dict[str, Any] | None:
        if not self.t:
            return None
        out = {"type": "chest", "t": self.t, "pressure_pa": self.pressure_pa, "mic": self.mic}
        self.t, self.pressure_pa, self.mic = [], [], []
        return out


@dataclass
class Requests:
    """The operator's requests in flight."""

    operator: str
    answer_within_s: float = ANSWER_WITHIN_S
    seq: int = 0
    pending: dict[int, tuple[str, float]] = field(default_factory=dict)  # seq → action, deadline

    def make(self, page_message: dict[str, Any], now: float) -> msg.WizardRequest | str:
        """A WizardRequest for a page's ``{"type": "request", "action": ...}``, or why not."""
        action = page_message.get("action")
        if page_message.get("type") != "request":
            return f"unknown message type {page_message.get('type')!r}"
        if action not in msg.WIZARD_ACTIONS:
            return f"unknown action {action!r}: one of {', '.join(msg.WIZARD_ACTIONS)}"
        self.seq += 1
        self.pending[self.seq] = (action, now + self.answer_within_s)
        return msg.WizardRequest(seq=self.seq, t=now, action=action, operator=self.operator)

    def answered(self, reply: msg.WizardReply) -> bool:
        """Whether ``reply`` answers one of ours (it names our operator and a pending number)."""
        if reply.operator != self.operator or reply.request_seq not in self.pending:
            return False
        del self.pending[reply.request_seq]
        return True

    def overdue(self, now: float) -> list[dict[str, Any]]:
        """Page replies for the requests nobody answered in time (each reported once)."""
        late = [(s, a) for s, (a, deadline) in self.pending.items() if now >= deadline]
        for s, _ in late:
            del self.pending[s]
        why = f"no answer from behavior within {self.answer_within_s:g} s"
        return [reply_page(s, a, False, why) for s, a in late]


def arms_page(
    cmd_id: str, command: str, event: str, text: str, *, final: bool, seq: int = 0
) -> dict[str, Any]:
    """One step of an arms command for the page: ``event`` is sent, an ArmEvent's kind, or
    unanswered; ``final`` once nothing more is awaited; ``seq`` the command's (the page shows
    the newest command's, and only logs news of an older one)."""
    return {
        "type": "arms",
        "id": cmd_id,
        "command": command,
        "event": event,
        "final": final,
        "text": text,
        "seq": seq,
    }


def arms_name(command: str) -> str:
    return "emergency stop" if command == "estop" else command


def arms_answer_text(command: str, event: str, detail: dict[str, Any]) -> str:
    """What an ArmEvent says to the operator, in a line."""
    name = arms_name(command)
    if event == "refused":
        return f"{name} refused by the arms: {detail.get('reason') or 'no reason given'}"
    if event == "stopped":
        return f"{name}: the arms stopped and stay open (they were {detail.get('was', '?')})"
    if event == "reset":
        phase = detail.get("phase", "?")
        if detail.get("latched") is False:
            return f"reset: nothing was latched; the arms take commands (phase {phase})"
        return f"reset: the emergency stop is over; the arms take commands again (phase {phase})"
    return f"{name}: {event} by the arms"


def fresh_id(command: str) -> str:
    """A command id nobody else uses: the arms answer with it."""
    return f"console-{command}-{uuid.uuid4().hex[:8]}"


@dataclass
class _Flight:
    command: str
    seq: int
    deadline: float
    late: bool = False


@dataclass
class ArmCommands:
    """The operator's emergency stops and resets in flight, each until the arms' final answer.

    Numbered as ``huggiebot operator`` numbers them (microseconds since 1970, always growing), so
    the arms, which refuse a number that does not grow per sender, take the console's after a
    restart too. One unanswered in time is reported once, and its answer still shown if it comes.
    """

    sender: str = access.CONSOLE
    answer_within_s: float = ANSWER_WITHIN_S
    new_id: Callable[[str], str] = fresh_id
    seq: int = 0
    flights: dict[str, _Flight] = field(default_factory=dict)

    def make(self, page_message: dict[str, Any], now: float) -> msg.ArmCommand | str:
        """An ArmCommand for a page's ``{"type": "arms", "command": "estop" | "reset"}``, or
        why not."""
        command = page_message.get("command")
        if page_message.get("type") != "arms":
            return f"unknown message type {page_message.get('type')!r}"
        if command not in ARM_COMMANDS:
            return f"unknown arms command {command!r}: one of {', '.join(ARM_COMMANDS)}"
        self.seq = max(self.seq + 1, int(now * 1_000_000))
        cmd_id = self.new_id(command)
        self.flights[cmd_id] = _Flight(command, self.seq, now + self.answer_within_s)
        while len(self.flights) > IN_FLIGHT:
            del self.flights[next(iter(self.flights))]
        return msg.ArmCommand(
            seq=self.seq, t=now, sender=self.sender, id=cmd_id, kind=command, params={}
        )

    def answer(self, event: msg.ArmEvent) -> dict[str, Any] | None:
        """The page's message for an ArmEvent about one of ours, or None (another's command,
        or one already answered)."""
        flight = self.flights.get(event.command_id)
        if flight is None:
            return None
        final = event.kind in (FINAL_ANSWERS[flight.command], "refused")
        if final:
            del self.flights[event.command_id]
        text = arms_answer_text(flight.command, event.kind, dict(event.detail))
        return arms_page(
            event.command_id, flight.command, event.kind, text, final=final, seq=flight.seq
        )

    def overdue(self, now: float) -> list[dict[str, Any]]:
        """Page messages for the commands the arms did not answer in time (each once)."""
        out = []
        for cmd_id, flight in self.flights.items():
            if flight.late or now < flight.deadline:
                continue
            flight.late = True
            why = (
                f"{arms_name(flight.command)}: no answer from the arms within "
                f"{self.answer_within_s:g} s (is the arms service running?)"
            )
            page = arms_page(cmd_id, flight.command, "unanswered", why, final=False, seq=flight.seq)
            out.append(page)
        return out
