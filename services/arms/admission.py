"""Which ArmCommands the arms take at all: a sender allowed to command them, a command stamped
near now, and one never seen before.

The router's access table already keeps everyone but behavior off ``arms/command``; this is the
second wall, for a bus without access control, a misconfigured one, or a recording replayed by
mistake. A command from a sender not in ``senders``, one stamped further than ``max_age_s``
from the arms' clock (an old command replayed), and one whose ``(sender, seq)`` was already
taken (a recent one replayed, or a duplicate) are refused with their reason. Numbers are
remembered for a few freshness windows, long enough that a replay is stale by the time it is
forgotten. They are not required to grow across processes: two processes sending as one sender
(a restarted behavior beside a dying one, an operator's ``bus pub``) must not lock each other
out.

The operator's channel, ``arms/operator``, has a gate of its own (``operators``, from the arms'
settings) and carries two kinds only: ``estop`` and ``reset``. A reset is taken from nowhere
else (``channel_refusal``): the end of an emergency stop is a person's deliberate act, never a
routine message from behavior, and the router's access table says the same.

A release, an emergency stop or the end of a held squeeze is never refused here: each can only
loosen the hold, and refusing one to guard against a forgery would trade a nuisance for a trap.
The gate still says what it would have objected to, so the shell can log it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from common.messages import ArmCommandKind

ALWAYS_TAKEN = frozenset(
    {ArmCommandKind.RELEASE, ArmCommandKind.ESTOP, ArmCommandKind.SQUEEZE_STOP}
)
"""Commands that can only loosen the hold."""
OPERATOR_KINDS = frozenset({ArmCommandKind.ESTOP, ArmCommandKind.RESET})
"""What the operator's channel carries."""
MEMORY = 4096
"""At most this many recent (sender, seq) pairs are remembered."""


@dataclass(frozen=True)
class Verdict:
    take: bool
    objection: str | None  # why the command looks wrong, even when it is taken anyway


@dataclass
class CommandGate:
    senders: frozenset[str]
    max_age_s: float
    _seen: set[tuple[str, int]] = field(default_factory=set)
    _order: deque[tuple[float, str, int]] = field(default_factory=deque)

    @classmethod
    def of(cls, senders: Iterable[str], max_age_s: float) -> CommandGate:
        return cls(frozenset(senders), max_age_s)

    @property
    def remember_s(self) -> float:
        return max(4.0 * self.max_age_s, 10.0)

    def check(self, sender: str, seq: int, t: float, kind: str, now: float) -> Verdict:
        """``now``: the arms' wall clock, on the same scale as the command's ``t``."""
        self._forget(now)
        objection = self._objection(sender, seq, t, now)
        if objection is None:
            self._seen.add((sender, seq))
            self._order.append((now, sender, seq))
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
        if (sender, seq) in self._seen:
            return f"duplicate: seq {seq} from {sender} was already taken"
        return None

    def _forget(self, now: float) -> None:
        while self._order and (
            len(self._order) >= MEMORY or now - self._order[0][0] > self.remember_s
        ):
            _, sender, seq = self._order.popleft()
            self._seen.discard((sender, seq))


def channel_refusal(kind: str, on_operator_channel: bool) -> str | None:
    """Why a command may not come the way it came, or None: a reset only on arms/operator,
    and nothing there but an emergency stop or a reset."""
    if on_operator_channel and kind not in OPERATOR_KINDS:
        return f"arms/operator carries only estop and reset, not {kind!r}"
    if kind == ArmCommandKind.RESET and not on_operator_channel:
        return "a reset is an operator's act: it is taken only on arms/operator"
    return None
