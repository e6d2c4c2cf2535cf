"""Bus messages as the console page's JSON, and the operator's requests: pure, no I/O.

:class:`Requests` numbers the page's requests, turns them into WizardRequests and keeps each
until the behavior answers it (a WizardReply with its number); one not answered within
``answer_within_s`` is reported to the page as unanswered, so an operator is never left
wondering whether a button did anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from common import messages as msg

CHEST_BATCH_S: Final = 0.1
ANSWER_WITHIN_S: Final = 2.0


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
