"""The behavior shell's pure half: bus messages → core events, core commands → bus messages.

Nothing here touches the bus or reads a clock; the shell passes in what it needs (sequence
numbers, command ids, monotonic readings), so every translation is tested without Zenoh.

Time base. Core events built from a message carry that message's own ``t`` (the source's
timestamp). Events the shell makes up — Ticks, ServicesReady/ServiceLost from liveliness —
need a "now" in the same time base even when no message arrives. :class:`MessageClock` gives
it: the latest message time seen, advanced by the monotonic time elapsed since that message
arrived, and never going backwards. Before the first message it is the service's wall clock
at start (every source on a live robot stamps Unix time), so the timers keep running through
silence — which is exactly when the staleness check has to fire — while a replay, whose
messages carry their recorded times, drives the same timers from its own time line.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal, TypeGuard

from common import messages as msg
from common.messages import ARM_EVENT_KINDS, ArmEventKind
from services.behavior import core, eq3

# --------------------------------------------------------------------------- messages → events


def contact_event(m: msg.ContactEvent) -> core.ContactOn | core.ContactOff:
    """Contact on counts as the hug's start only once perception has taken its baseline."""
    if m.on:
        return core.ContactOn(m.t, has_baseline=m.baseline_pa is not None)
    return core.ContactOff(m.t)


def gesture_event(m: msg.GestureEstimate) -> core.GestureDetected:
    label = m.label
    if not eq3.is_gesture(label):  # the message check already refuses this
        raise ValueError(f"gesture label {label!r} is not one of {eq3.GESTURES}")
    return core.GestureDetected(m.t, label, dict(zip(msg.GESTURES, m.probabilities, strict=True)))


def user_event(m: msg.UserObservation) -> core.UserSeen | core.UserGone:
    if not m.present:
        return core.UserGone(m.t)
    return core.UserSeen(
        m.t,
        present=True,
        distance_m=m.distance_m,
        height_m=m.height_m,
        approaching=m.approaching,
        in_personal_space=m.in_personal_space,
        track_id=m.track_id,
    )


def _is_arm_event_kind(kind: str) -> TypeGuard[ArmEventKind]:
    return kind in ARM_EVENT_KINDS


def arm_event(m: msg.ArmEvent) -> core.ArmsReport:
    kind = m.kind
    if not _is_arm_event_kind(kind):
        raise ValueError(f"arm event kind {kind!r} is unknown to the behavior core")
    return core.ArmsReport(m.t, kind, dict(m.detail))


def _is_wizard_action(action: str) -> TypeGuard[core.WizardAction]:
    return action in core.WIZARD_ACTIONS


def wizard_event(m: msg.WizardRequest) -> core.WizardTrigger:
    action = m.action
    if not _is_wizard_action(action):
        raise ValueError(f"wizard action {action!r} is not one of {core.WIZARD_ACTIONS}")
    return core.WizardTrigger(m.t, action, m.operator)


def chest_problem(m: msg.SensorStatus) -> str | None:
    """What is wrong with the chest data, if anything (the paper's pilot lesson: a silently
    halved sample rate made the robot feel random)."""
    if not m.connected:
        return f"chest board disconnected ({m.port})"
    if m.rate_low:
        return f"chest sample rate low ({m.rate_hz:.1f} Hz)"
    if m.rate_high:
        return f"chest sample rate high ({m.rate_hz:.1f} Hz): not the board it claims to be"
    return None


def chest_event(m: msg.SensorStatus) -> core.StaleInput | None:
    """A status that makes the chest data unusable (:func:`chest_problem`) is stale input to
    the core, which lets go of anyone held (``stale:chest``); a fine one is no event."""
    if chest_problem(m) is None:
        return None
    return core.StaleInput(m.t, "chest")


# --------------------------------------------------------------------------- commands → messages


def command_id(run: str, seq: int) -> str:
    """Unique per command and per run, so the arms' events can be matched to what we sent."""
    return f"{run}-b{seq}"


SENDER = "behavior"


def arm_command_message(c: core.MoveArms, seq: int, run: str) -> msg.ArmCommand:
    return msg.ArmCommand(
        seq=seq,
        t=c.t,
        sender=SENDER,
        id=command_id(run, seq),
        kind=str(c.kind),
        params=dict(c.params),
    )


def first_command_seq(wall_now: float) -> int:
    """Where this run's ArmCommand numbers start: microseconds since 1970, so a restarted
    behavior never reuses a number the arms remember (they refuse a number taken before)."""
    return int(wall_now * 1_000_000)


def speech_message(c: core.Say, seq: int) -> msg.Speech:
    return msg.Speech(seq=seq, t=c.t, text=c.text)


def reply_message(c: core.Answer, seq: int, request: msg.WizardRequest | None) -> msg.WizardReply:
    """The answer to ``request`` (the one the core was handling when it answered)."""
    return msg.WizardReply(
        seq=seq,
        t=c.t,
        request_seq=request.seq if request is not None else 0,
        operator=request.operator if request is not None else "",
        action=c.action,
        accepted=c.accepted,
        reason=c.reason,
    )


def state_message(c: core.StateChanged, seq: int) -> msg.BehaviorState:
    return msg.BehaviorState(seq=seq, t=c.t, state=c.state.value, reason=c.reason)


def decision_message(c: core.Decision, seq: int) -> msg.BehaviorDecision:
    """Probabilities in GESTURES order (hold, rub, pat, squeeze), as the message defines."""
    return msg.BehaviorDecision(
        seq=seq,
        t=c.t,
        index=c.index,
        trigger=c.trigger_action,
        mode=c.mode,
        probabilities=probabilities_row(c.probabilities),
        draw=c.draw,
        chosen=c.chosen,
        excluded=tuple(c.excluded),
    )


# --------------------------------------------------------------------------------- the clock


@dataclass
class MessageClock:
    """'Now' in message time: the latest message time plus the monotonic time since it came.

    ``start_t`` is the wall clock at start and ``start_mono`` the monotonic reading then.

    A message moves the clock ahead at most to what the clock reads when it arrives plus
    ``max_ahead_s`` (latency, other hosts' clocks); one stamped further ahead is refused, so
    one bad clock (a SensorStatus at t = 9e10 once pushed every timer past its deadline, for
    good) cannot poison it. ``agree`` such messages in a row, in order and as far apart as the
    monotonic time between them allows, are a real new time line (the host was suspended, a
    replay skipped a long silence) and move the clock there. A replay played fast is followed
    message by message: each is only a little ahead of the one before.
    """

    start_t: float
    start_mono: float
    max_ahead_s: float = field(default=5.0, kw_only=True)
    agree: int = field(default=3, kw_only=True)
    refused: int = field(init=False, default=0)
    reanchors: int = field(init=False, default=0)
    _base_t: float = field(init=False)
    _base_mono: float = field(init=False)
    _latest: float | None = field(init=False, default=None)
    _last_now: float | None = field(init=False, default=None)
    _ahead: int = field(init=False, default=0)  # messages refused in a row, in order
    _ahead_last: tuple[float, float] | None = field(init=False, default=None)  # (t, mono)

    def __post_init__(self) -> None:
        self._base_t, self._base_mono = self.start_t, self.start_mono

    def observe(self, t: float, mono: float) -> bool:
        """A message stamped ``t`` arrived at monotonic time ``mono``; False when its time is
        refused as too far ahead (the message's own ``t`` should not be trusted either)."""
        if t <= self._base_t + max(0.0, mono - self._base_mono) + self.max_ahead_s:
            self._ahead, self._ahead_last = 0, None
            self._accept(t, mono)
            return True
        last = self._ahead_last
        if last is not None and not last[0] <= t <= last[0] + mono - last[1] + self.max_ahead_s:
            self._ahead = 0  # not on the same time line as the refused ones before it
        self._ahead += 1
        self._ahead_last = (t, mono)
        if self._ahead < self.agree:
            self.refused += 1
            return False
        self._ahead, self._ahead_last = 0, None
        self.reanchors += 1
        self._accept(t, mono)
        return True

    def _accept(self, t: float, mono: float) -> None:
        if self._latest is None:
            self._last_now = None  # the first message sets the time line, even if behind
        if self._latest is None or t > self._latest:
            self._latest = t
            self._base_t, self._base_mono = t, mono

    def now(self, mono: float) -> float:
        value = self._base_t + max(0.0, mono - self._base_mono)
        if self._last_now is not None:
            value = max(value, self._last_now)
        self._last_now = value
        return value


# ------------------------------------------------------------------------------- readiness


@dataclass
class Readiness:
    """Which needed services are alive; says when the set becomes complete or breaks.

    A service in ``gated`` (the arms) also has to say, in a status of its own since it came
    alive, that it can work: an arms service that is alive but still waiting for its driver's
    first joint feedback would refuse the invitation, and the visitor would hear "Can I have a
    hug?" from a robot whose arms do not rise. Once the set is complete, a later bad status
    does not break it (the arms report their own faults as ArmEvents)."""

    needed: frozenset[str]
    gated: frozenset[str] = frozenset()
    alive: set[str] = field(default_factory=set)
    usable: dict[str, str | None] = field(default_factory=dict)
    """A gated service's latest status since it came alive: None = fine, else what is wrong."""
    ready: bool = False

    @classmethod
    def of(cls, needed: Iterable[str], gated: Iterable[str] = ()) -> Readiness:
        needed = frozenset(needed)
        return cls(needed, frozenset(gated) & needed)

    @property
    def missing(self) -> list[str]:
        return sorted(self.needed - self.alive)

    @property
    def waiting(self) -> dict[str, str]:
        """Gated services that are alive but not yet usable, with why."""
        out = {}
        for name in sorted(self.gated & self.alive):
            if name not in self.usable:
                out[name] = "no status yet"
            elif (problem := self.usable[name]) is not None:
                out[name] = problem
        return out

    def check(self) -> bool:
        """True exactly when the set has just become complete (also for an empty set)."""
        if self.ready or self.missing or self.waiting:
            return False
        self.ready = True
        return True

    def update(self, service: str, alive: bool) -> Literal["ready", "lost"] | None:
        """'ready' when the needed set has just become complete, 'lost' when a needed service
        of a complete set has just gone; services that are not needed are ignored."""
        if service not in self.needed:
            return None
        if alive:
            self.alive.add(service)
            return "ready" if self.check() else None
        self.alive.discard(service)
        self.usable.pop(service, None)  # a new process must say again that it can work
        if self.ready:
            self.ready = False
            return "lost"
        return None

    def status(self, service: str, problem: str | None) -> Literal["ready"] | None:
        """A gated service's status: 'ready' when it completes the set."""
        if service not in self.gated:
            return None
        self.usable[service] = problem
        return "ready" if self.check() else None


def arms_problem(m: msg.ServiceStatus) -> str | None:
    """What keeps the arms from moving, from their status (None: they can move). Only a fault
    counts: it clears by itself when the driver's feedback is back, while a stopped arm waits
    for the rest command that behavior sends once it is ready. A status without a phase (an
    arms stand-in) counts as able."""
    if m.detail.get("phase") == msg.ArmPhase.FAULT:
        return f"fault: {m.detail.get('fault', 'no reason given')}"
    return None


def probabilities_row(probs: Mapping[eq3.Gesture, float]) -> tuple[float, ...]:
    """A probability mapping in GESTURES order (what BehaviorDecision carries)."""
    return tuple(float(probs.get(g, 0.0)) for g in eq3.GESTURES)
