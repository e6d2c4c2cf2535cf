"""Which ArmCommands the arms take at all: a sender allowed to command them, a command stamped
near now, and a sequence number that only grows per sender.

The router's access table already keeps everyone but behavior off ``arms/command``; this is the
second wall, for a bus without access control, a misconfigured one, or a recording replayed by
mistake. A duplicate, a replayed old command, a stale or future-stamped one, or one from a
sender not in ``senders`` is refused with its reason.

A release or an emergency stop is never refused here: opening the arms can only let someone
go, and refusing it to guard against a forgery would trade a nuisance for a trap. The gate still
says what it would have objected to, so the shell can log it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

ALWAYS_TAKEN = frozenset({"release", "estop"})


@dataclass(frozen=True)
class Verdict:
    take: bool
    objection: str | None  # why the command looks wrong, even when it is taken anyway


@dataclass
class CommandGate:
    senders: frozenset[str]
    max_age_s: float
    last_seq: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, senders: Iterable[str], max_age_s: float) -> CommandGate:
        return cls(frozenset(senders), max_age_s)

    def check(self, sender: str, seq: int, t: float, kind: str, now: float) -> Verdict:
        """``now``: the arms' wall clock, on the same scale as the command's ``t``."""
        objection = self._objection(sender, seq, t, now)
        if objection is None:
            self.last_seq[sender] = seq
            return Verdict(True, None)
        return Verdict(kind in ALWAYS_TAKEN, objection)

    def _objection(self, sender: str, seq: int, t: float, now: float) -> str | None:
        if sender not in self.senders:
            allowed = ", ".join(sorted(self.senders)) or "nobody"
            return f"sender {sender!r} may not command the arms (allowed: {allowed})"
        if self.max_age_s > 0:
            age = now - t
            if age > self.max_age_s:
                return f"stale: stamped {age:.2f} s ago (limit {self.max_age_s:g} s)"
            if age < -self.max_age_s:
                return f"stamped {-age:.2f} s in the future (limit {self.max_age_s:g} s)"
        last = self.last_seq.get(sender)
        if last is not None and seq <= last:
            what = "duplicate" if seq == last else "replayed"
            return f"{what}: seq {seq} from {sender} is not after {last}"
        return None
