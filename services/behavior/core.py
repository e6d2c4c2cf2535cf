"""The hug state machine of HuggieBot 3.0 (paper §06, Fig. robot_state_diagram) as a pure function.

``step(state, event) -> (state, commands)``: no bus, no clock, no threads. Time comes only from
``event.t`` (message time, seconds), so a replay at any speed gives the same decisions.

    IDLE --user in personal space, all services ready--> INVITING   (arms up, "Can I have a hug?")
    INVITING --user starts approaching--> CLOSING                   (embrace at averaged height)
    CLOSING --arms closed--> EMBRACED --ContactOn with baseline--> HUGGING
    HUGGING --rub/pat (or squeeze answered by rub/pat)--> ROBOT_GESTURE --2.5 s--> HUGGING
    HUGGING --squeeze answered by squeeze--> SQUEEZING --hold detected--> HUGGING
    HUGGING --1.5 s of hold--> proactive gesture (ROBOT_GESTURE) or nothing (drawn hold)
    any --contact off (held through a short re-grip) / arms let go (torque)--> release at once
    RELEASING --arms released / at rest--> IDLE, which invites again only once the user has left
    RELEASING --no answer within release_ack_timeout_s--> FAULT (release re-sent meanwhile)
    any --needed service lost / arm fault--> FAULT (release sent) --cause gone--> IDLE (rest sent)

The safe state is arms open, so a release is never fire-and-forget: RELEASING re-sends it every
``release_retry_s`` until the arms answer (``released`` or ``at_rest``), and enters FAULT
(``release_unacknowledged``) if they stay silent; FAULT re-sends it every ``fault_retry_s``
until the arms report ``at_rest``, and is left (sending ``rest``) once every needed service is
alive, no arm fault is outstanding and ``fault_hold_s`` has passed. A fresh machine, like one
after a release or a fault, invites nobody until its personal space has been seen empty.

Wizard-of-Oz mode (``BehaviorSettings.wizard``, the elicitation study's setup): gestures are
still received but never answered by a draw; an operator's :class:`WizardTrigger` asks for the
response instead, under the same safety rules (releases, re-grip guard, staleness, faults are
unchanged). Every request is answered with one :class:`Answer`: carried out, or refused with the
reason. An operator's release is carried out in any mode (autonomous too) and is never refused:
when nothing is held the answer says so.

Randomness: the generator state lives in the state value as ``(seed, draws)``; decision number
n uses ``random.Random(f"{seed}:{n}")``, so a run is reproducible from the seed and every
:class:`Decision` names its index and uniform draw.

Staleness is judged here, from message times: during a hug every perception message (gesture
or contact) refreshes ``last_input_t``; any later event (normally a :class:`Tick`) finding it
older than ``stale_after_s`` releases. Every service's 1 Hz status (:class:`StatusSeen`) is
remembered for the services in ``hold_needs``; in every holding phase (closing included) one
of them silent for more than ``status_stale_s`` releases. The shell may also send
:class:`StaleInput` for what it alone can see (e.g. the chest sample rate), which releases too.
"""

from __future__ import annotations

import enum
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Final, Literal

from common.messages import ArmEventKind
from services.behavior import eq3
from services.behavior.eq3 import HOLD, SQUEEZE, Gesture, ResponseModel

INVITE_TEXT: Final = "Can I have a hug, please?"
RELEASE_UNACKNOWLEDGED: Final = "release_unacknowledged"
"""The FAULT reason when the arms never answered a release (the shell logs it at ERROR)."""
ARMS_SERVICE: Final = "arms"
"""The service that sends the ArmEvents; losing it forgets its arm fault (a new one reports its
own), so a restarted arms process that starts at rest cannot hold FAULT forever."""


class Phase(enum.StrEnum):
    IDLE = "idle"
    INVITING = "inviting"
    CLOSING = "closing"
    EMBRACED = "embraced"
    HUGGING = "hugging"
    ROBOT_GESTURE = "robot_gesture"
    SQUEEZING = "squeezing"
    RELEASING = "releasing"
    FAULT = "fault"


HOLDING: Final = frozenset(
    {Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING, Phase.ROBOT_GESTURE, Phase.SQUEEZING}
)
"""Phases in which the arms are around (or closing on) a person."""
IN_HUG: Final = frozenset({Phase.HUGGING, Phase.ROBOT_GESTURE, Phase.SQUEEZING})
"""Phases after the baseline, in which gestures are answered and inputs must stay fresh."""


# --------------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class BehaviorSettings:
    """Timings, the beyond-the-paper conveniences and the safety rules.

    ``BehaviorSettings.paper()`` is v3.0 as published for the conveniences (re-grip guard,
    invitation and contact timeouts, perception staleness); the safety rules below (release
    retries, the way out of FAULT, the closing timeout, status staleness) are not conveniences
    and stay on in paper mode too: v3.0 had no answer to these failures at all.

    regrip_guard_s: a contact-off shorter than this does not release (paper §10 future work:
        "if the pressure decreases and increases again quickly, the robot should not release").
        Default 0.5 s: lifting the hands and putting them back to re-grip takes a few hundred
        milliseconds, while half a second is the most extra hold we accept for someone who
        really let go; it is small next to the seconds the speed-limited JACO arms take to
        open, and a lean-back (arm torque release) is never delayed. 0 = release at once.
    invite_timeout_s: nobody approaches within this → arms to rest, back to idle (None = wait
        forever, as v3.0 did).
    end_invite_on_user_gone: the invited user disappears → arms to rest (False = v3.0).
    stale_after_s: during a hug, no perception message for longer than this → release (perception
        runs at about 4.5 Hz, so 1 s is four missed outputs). None = never (v3.0).
    contact_timeout_s: arms closed but no contact with a baseline within this → release (nobody
        is there to hug). None = wait forever.
    wizard: Wizard-of-Oz mode: no automatic responses (no draws, no proactive gestures); an
        operator's WizardTrigger chooses them.

    Safety rules (message time, checked on Ticks where noted):
    closing_timeout_s: no ``closed`` from the arms this long after the embrace began → release
        (closing takes about 5-8 s in simulation; 20 s leaves room for slow, careful arms).
    release_retry_s: in RELEASING, re-send the release this often (Ticks) until answered.
    release_ack_timeout_s: no ``released``/``at_rest`` this long after the release → FAULT
        (``release_unacknowledged``).
    fault_retry_s: in FAULT, re-send the release this often (Ticks) until ``at_rest``.
    fault_hold_s: FAULT lasts at least this long, so a flapping cause cannot bounce the robot
        between FAULT and IDLE at Tick rate.
    status_stale_s: while holding, a service of ``hold_needs`` whose status (1 Hz) was seen and
        then stays silent longer than this releases (``stale:<service>``): its worker may be
        frozen even though its liveliness token lives on. Also: no invitation while one is silent.
    heartbeat_stale_s: the same for a ``hold_needs`` service's Heartbeat, for those that send
        one: perception does (10 Hz while it classifies chest samples), so a frozen perception
        or a silent chest board is let go of within half a second, baseline taken or not.
    hold_needs: the services whose statuses (and heartbeats) are watched that way.
    """

    ignore_s: float = 2.5
    proactive_hold_s: float = 1.5
    height_samples: int = 5
    invite_text: str = INVITE_TEXT
    regrip_guard_s: float = 0.5
    invite_timeout_s: float | None = 30.0
    end_invite_on_user_gone: bool = True
    stale_after_s: float | None = 1.0
    contact_timeout_s: float | None = 10.0
    wizard: bool = False
    closing_timeout_s: float = 20.0
    release_retry_s: float = 0.5
    release_ack_timeout_s: float = 3.0
    fault_retry_s: float = 1.0
    fault_hold_s: float = 1.0
    status_stale_s: float = 2.5
    heartbeat_stale_s: float = 0.5
    hold_needs: tuple[str, ...] = ("sensor", "perception", "arms")

    def __post_init__(self) -> None:
        for name in ("ignore_s", "proactive_hold_s", "regrip_guard_s", "fault_hold_s"):
            _check_duration(name, getattr(self, name))
        for name in ("invite_timeout_s", "stale_after_s", "contact_timeout_s"):
            value = getattr(self, name)
            if value is not None:
                _check_duration(name, value)
        for name in (
            "closing_timeout_s",
            "release_retry_s",
            "release_ack_timeout_s",
            "fault_retry_s",
            "status_stale_s",
            "heartbeat_stale_s",
        ):
            value = getattr(self, name)
            _check_duration(name, value)
            if value == 0:
                raise ValueError(f"{name}: a safety rule cannot be turned off (0)")
        if self.height_samples < 1:
            raise ValueError(f"height_samples: {self.height_samples} must be at least 1")

    @classmethod
    def paper(cls) -> BehaviorSettings:
        """HuggieBot 3.0 as published: no guard, no timeouts, no perception staleness check.

        The safety rules (release retries, leaving FAULT, closing timeout, status staleness)
        keep their defaults: they are safety, not conveniences."""
        return cls(
            regrip_guard_s=0.0,
            invite_timeout_s=None,
            end_invite_on_user_gone=False,
            stale_after_s=None,
            contact_timeout_s=None,
        )


def _check_duration(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: {value!r} must be a finite number of seconds >= 0")


# ----------------------------------------------------------------------------------- events


@dataclass(frozen=True)
class ServicesReady:
    """Every service the behavior needs is alive and healthy (sent again after a recovery)."""

    t: float


@dataclass(frozen=True)
class ServiceLost:
    t: float
    name: str


@dataclass(frozen=True)
class UserSeen:
    t: float
    present: bool
    distance_m: float | None = None
    height_m: float | None = None
    approaching: bool = False
    in_personal_space: bool = False


@dataclass(frozen=True)
class UserGone:
    t: float


@dataclass(frozen=True)
class ContactOn:
    """Perception: hands on the back chamber; ``has_baseline`` once its baseline is taken."""

    t: float
    has_baseline: bool = True


@dataclass(frozen=True)
class ContactOff:
    t: float


@dataclass(frozen=True)
class GestureDetected:
    t: float
    label: Gesture
    probabilities: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not eq3.is_gesture(self.label):
            raise ValueError(f"GestureDetected.label: {self.label!r} is not one of {eq3.GESTURES}")


@dataclass(frozen=True)
class ArmEvent:
    """From the arms service. 'released' carries ``detail['reason']``: 'command' when it
    answers our release, anything else (e.g. 'torque') when the arms let go on their own.
    'at_rest' counts only as the end of a release; 'accepted' and the gesture events are
    informational."""

    t: float
    kind: ArmEventKind
    detail: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Tick:
    """Time passes; drives the timers. Send at 10 Hz or more, in the message time base."""

    t: float


@dataclass(frozen=True)
class StaleInput:
    t: float
    which: str


@dataclass(frozen=True)
class StatusSeen:
    """A service's ServiceStatus arrived: its worker still runs (every service sends one a
    second, from the worker that also handles its messages)."""

    t: float
    service: str


@dataclass(frozen=True)
class HeartbeatSeen:
    """A service's Heartbeat arrived: its logic processed data just now (perception sends one
    at up to 10 Hz while it classifies chest samples, so it also proves the chest streams)."""

    t: float
    service: str


WizardAction = Literal["rub", "pat", "squeeze", "squeeze_start", "squeeze_stop", "release"]
WIZARD_ACTIONS: Final[tuple[WizardAction, ...]] = (
    "rub",
    "pat",
    "squeeze",
    "squeeze_start",
    "squeeze_stop",
    "release",
)


@dataclass(frozen=True)
class WizardTrigger:
    """An operator's request in Wizard-of-Oz mode. 'rub', 'pat' and 'squeeze' are fixed-length
    gestures; 'squeeze_start'/'squeeze_stop' bracket a held squeeze; 'release' ends the hug."""

    t: float
    action: WizardAction
    operator: str = ""


Event = (
    ServicesReady
    | ServiceLost
    | UserSeen
    | UserGone
    | ContactOn
    | ContactOff
    | GestureDetected
    | ArmEvent
    | Tick
    | StaleInput
    | StatusSeen
    | HeartbeatSeen
    | WizardTrigger
)

# --------------------------------------------------------------------------------- commands

ArmCommandKind = Literal[
    "invite", "embrace", "gesture", "squeeze_start", "squeeze_stop", "release", "rest"
]
DecisionMode = Literal["discrete", "modal", "layered", "proactive", "wizard"]
Param = float | str | None


@dataclass(frozen=True)
class ArmCommand:
    """'gesture' is a fixed-length discrete gesture; 'squeeze_start'/'squeeze_stop' bracket the
    modal squeeze, held for as long as the user squeezes. 'release' is idempotent."""

    t: float
    kind: ArmCommandKind
    params: Mapping[str, Param] = field(default_factory=dict)


@dataclass(frozen=True)
class Say:
    t: float
    text: str


@dataclass(frozen=True)
class StateChanged:
    t: float
    state: Phase
    reason: str


@dataclass(frozen=True)
class Decision:
    """One Eq. 3 draw, published so a study can be analysed and replayed.

    ``index`` is the draw number n (generator ``Random(f"{seed}:{n}")``); ``draw`` the uniform
    number stacked against ``probabilities`` (in hold, rub, pat, squeeze order).
    """

    t: float
    trigger_action: Gesture
    probabilities: Mapping[Gesture, float]
    draw: float
    chosen: Gesture
    excluded: tuple[Gesture, ...]
    mode: DecisionMode
    index: int


@dataclass(frozen=True)
class Answer:
    """The answer to one operator request (for the operator and the log): carried out or
    refused, and why."""

    t: float
    action: WizardAction
    accepted: bool
    reason: str = ""


def _refuse(t: float, action: WizardAction, reason: str) -> Answer:
    return Answer(t, action, False, reason)


Command = ArmCommand | Say | StateChanged | Decision | Answer

# ------------------------------------------------------------------------------------ state


@dataclass(frozen=True)
class BehaviorState:
    """Everything the machine knows; a value, replaced on every step.

    ``await_user_leave`` starts true: a behavior that (re)starts must not invite the person it
    may just have released until its personal space has been seen empty once. ``release_sent``
    is when an outstanding release was last sent (None: none outstanding), ``release_retries``
    how often it was re-sent. ``status_seen`` holds (service, last status time) for
    ``hold_needs``. ``arms_ok`` is false from an arm ``fault`` until the arms report ``at_rest``.
    """

    model: ResponseModel = field(repr=False)
    settings: BehaviorSettings = field(repr=False)
    seed: int = 0
    draws: int = 0
    phase: Phase = Phase.IDLE
    since: float = 0.0
    ready: bool = False
    arms_ok: bool = True
    user_in_space: bool = False
    user_approaching: bool = False
    await_user_leave: bool = True
    heights: tuple[float, ...] = ()
    contact: bool = False
    baseline: bool = False
    contact_off_since: float | None = None
    last_input_t: float | None = None
    ignore_until: float | None = None
    gesture: Gesture | None = None
    hold_since: float | None = None
    last_action: Gesture = HOLD
    release_sent: float | None = None
    release_retries: int = 0
    release_reason: str = ""
    status_seen: tuple[tuple[str, float], ...] = ()
    heartbeat_seen: tuple[tuple[str, float], ...] = ()


def initial_state(
    model: ResponseModel,
    settings: BehaviorSettings | None = None,
    seed: int = 0,
    t: float = 0.0,
) -> BehaviorState:
    """Idle, waiting for ServicesReady and for its personal space to be seen empty once."""
    return BehaviorState(model=model, settings=settings or BehaviorSettings(), seed=seed, since=t)


Out = tuple[BehaviorState, list[Command]]

# ------------------------------------------------------------------------------------- step


def step(state: BehaviorState, event: Event) -> tuple[BehaviorState, tuple[Command, ...]]:
    """Advance the timers to ``event.t``, then handle the event."""
    state = _note_input(state, event)
    state, timed = _advance(state, event.t)
    state, handled = _dispatch(state, event)
    return state, (*timed, *handled)


def _dispatch(state: BehaviorState, event: Event) -> Out:
    match event:
        case ServicesReady(t=t):
            return _on_ready(state, t)
        case ServiceLost(t=t, name=name):
            state = replace(state, ready=False, arms_ok=state.arms_ok or name == ARMS_SERVICE)
            return _fault(state, t, f"service_lost:{name}")
        case UserSeen():
            return _on_user(state, event)
        case UserGone(t=t):
            return _on_user(state, UserSeen(t=t, present=False))
        case ContactOn(t=t, has_baseline=has_baseline):
            return _on_contact_on(state, t, has_baseline)
        case ContactOff(t=t):
            return _on_contact_off(state, t)
        case GestureDetected(t=t, label=label):
            return _on_gesture(state, t, label)
        case ArmEvent():
            return _on_arm(state, event)
        case StaleInput(t=t, which=which):
            return _on_stale(state, t, which)
        case WizardTrigger():
            return _on_wizard(state, event)
        case Tick(t=t):
            return _on_tick(state, t)
        case StatusSeen() | HeartbeatSeen():
            return state, []  # noted before the timers ran (_note_input)


def _note_input(state: BehaviorState, event: Event) -> BehaviorState:
    """A perception message during a hug proves perception (and the chest behind it) alive;
    a status proves its service's worker alive, at the status's own time."""
    if isinstance(event, StatusSeen):
        return _note_status(state, event)
    if isinstance(event, HeartbeatSeen):
        seen = dict(state.heartbeat_seen)
        seen[event.service] = event.t
        return replace(state, heartbeat_seen=tuple(sorted(seen.items())))
    if state.phase in IN_HUG and isinstance(event, GestureDetected | ContactOn | ContactOff):
        return replace(state, last_input_t=event.t)
    return state


def _note_status(state: BehaviorState, ev: StatusSeen) -> BehaviorState:
    if ev.service not in state.settings.hold_needs:
        return state
    seen = dict(state.status_seen)
    seen[ev.service] = ev.t  # the latest one, not the largest t: one bad stamp cannot linger
    return replace(state, status_seen=tuple(sorted(seen.items())))


def silent_services(state: BehaviorState, t: float) -> tuple[str, ...]:
    """The services of ``hold_needs`` seen once and silent since: their status for more than
    ``status_stale_s``, or their heartbeat (those that send one) for ``heartbeat_stale_s``."""
    out = []
    for seen, limit in (
        (dict(state.status_seen), state.settings.status_stale_s),
        (dict(state.heartbeat_seen), state.settings.heartbeat_stale_s),
    ):
        out += [n for n in state.settings.hold_needs if n in seen and t > seen[n] + limit]
    return tuple(dict.fromkeys(out))


# ----------------------------------------------------------------------------------- timers


def _advance(state: BehaviorState, t: float) -> Out:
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


def _regrip_expiry(state: BehaviorState, t: float) -> Out:
    off = state.contact_off_since
    if off is not None and t >= off + state.settings.regrip_guard_s:
        return _release(state, t, "contact_off")
    return state, []


def _stale_expiry(state: BehaviorState, t: float) -> Out:
    limit, last = state.settings.stale_after_s, state.last_input_t
    if state.phase in IN_HUG and limit is not None and last is not None and t > last + limit:
        return _release(state, t, "stale:perception")
    return state, []


def _status_expiry(state: BehaviorState, t: float) -> Out:
    """A needed service's status went silent: let go (or lower an invitation: nobody can be
    hugged safely now)."""
    if state.phase not in HOLDING and state.phase is not Phase.INVITING:
        return state, []
    silent = silent_services(state, t)
    if not silent:
        return state, []
    if state.phase is Phase.INVITING:
        return _end_invite(state, t, f"stale:{silent[0]}")
    return _release(state, t, f"stale:{silent[0]}")


def _closing_expiry(state: BehaviorState, t: float) -> Out:
    if state.phase is Phase.CLOSING and t >= state.since + state.settings.closing_timeout_s:
        return _release(state, t, "closing_timeout")
    return state, []


def _window_expiry(state: BehaviorState, t: float) -> Out:
    """The ignore window after a discrete response closes; detections count again."""
    if state.ignore_until is None or t < state.ignore_until:
        return state, []
    state = replace(state, ignore_until=None, gesture=None, hold_since=None)
    if state.phase is Phase.ROBOT_GESTURE:
        return _goto(state, Phase.HUGGING, t, "ignore_window_over")
    return state, []


def _invite_expiry(state: BehaviorState, t: float) -> Out:
    limit = state.settings.invite_timeout_s
    if state.phase is Phase.INVITING and limit is not None and t >= state.since + limit:
        return _end_invite(state, t, "invite_timeout")
    return state, []


def _contact_expiry(state: BehaviorState, t: float) -> Out:
    limit = state.settings.contact_timeout_s
    if state.phase is Phase.EMBRACED and limit is not None and t >= state.since + limit:
        return _release(state, t, "no_contact")
    return state, []


# -------------------------------------------------------------------------- phase helpers


def _goto(state: BehaviorState, phase: Phase, t: float, reason: str) -> Out:
    if phase is state.phase:
        return state, []
    return replace(state, phase=phase, since=t), [StateChanged(t, phase, reason)]


def _clear_hug(state: BehaviorState) -> BehaviorState:
    return replace(
        state,
        baseline=False,
        contact_off_since=None,
        last_input_t=None,
        ignore_until=None,
        gesture=None,
        hold_since=None,
        heights=(),
        last_action=HOLD,
    )


def _release(state: BehaviorState, t: float, reason: str) -> Out:
    """Open the arms now, whatever the robot is doing; idempotent in every phase. From a
    holding phase or an invitation it waits, re-sending, for the arms' answer (RELEASING)."""
    cmds: list[Command] = [ArmCommand(t, "release", {"reason": reason})]
    state = _clear_hug(state)
    if state.phase is Phase.IDLE:
        return state, cmds
    if state.phase is Phase.RELEASING:
        return replace(state, release_sent=t), cmds
    if state.phase is Phase.FAULT:
        pending = state.release_sent is not None
        return replace(state, release_sent=t if pending else None), cmds
    state = _pending_release(replace(state, await_user_leave=True), t, reason)
    state, changed = _goto(state, Phase.RELEASING, t, reason)
    return state, cmds + changed


def _pending_release(state: BehaviorState, t: float, reason: str) -> BehaviorState:
    return replace(state, release_sent=t, release_retries=0, release_reason=reason)


def _resend_release(state: BehaviorState, t: float) -> Out:
    n = state.release_retries + 1
    cmd = ArmCommand(t, "release", {"reason": state.release_reason, "retry": n})
    return replace(state, release_sent=t, release_retries=n), [cmd]


def _no_pending_release(state: BehaviorState) -> BehaviorState:
    return replace(state, release_sent=None, release_retries=0, release_reason="")


def _fault(state: BehaviorState, t: float, reason: str) -> Out:
    """Safe stop: release, whatever the phase (the arms accept it in every phase, and it is
    idempotent), keep re-sending until the arms are at rest, and invite nobody who is still
    close. Left on a Tick once the cause is gone (:func:`_on_tick`)."""
    if state.phase is Phase.FAULT:
        return state, []
    state = _pending_release(replace(_clear_hug(state), await_user_leave=True), t, reason)
    state, changed = _goto(state, Phase.FAULT, t, reason)
    return state, [ArmCommand(t, "release", {"reason": reason}), *changed]


def _on_tick(state: BehaviorState, t: float) -> Out:
    """Time-driven retries and the way out of FAULT (message time: replays behave the same)."""
    s = state.settings
    if state.phase is Phase.RELEASING:
        if t >= state.since + s.release_ack_timeout_s:
            # Silent arms are as suspect as faulted ones: only at_rest ends this fault.
            return _fault(replace(state, arms_ok=False), t, RELEASE_UNACKNOWLEDGED)
        if state.release_sent is not None and t >= state.release_sent + s.release_retry_s:
            return _resend_release(state, t)
    elif state.phase is Phase.FAULT:
        if state.ready and state.arms_ok and t >= state.since + s.fault_hold_s:
            state, changed = _goto(_no_pending_release(state), Phase.IDLE, t, "fault_cleared")
            return state, [ArmCommand(t, "rest", {"reason": "fault_cleared"}), *changed]
        if state.release_sent is not None and t >= state.release_sent + s.fault_retry_s:
            return _resend_release(state, t)
    return state, []


def _end_invite(state: BehaviorState, t: float, reason: str) -> Out:
    state = replace(state, await_user_leave=True, heights=())
    state, changed = _goto(state, Phase.IDLE, t, reason)
    return state, [ArmCommand(t, "rest", {"reason": reason}), *changed]


# -------------------------------------------------------------------- services and the user


def _on_ready(state: BehaviorState, t: float) -> Out:
    """Readiness is a flag; FAULT is left on a Tick (:func:`_on_tick`), never here."""
    return _maybe_invite(replace(state, ready=True), t)


def _on_user(state: BehaviorState, ev: UserSeen) -> Out:
    in_space = ev.present and ev.in_personal_space
    rising = ev.present and ev.approaching and not state.user_approaching
    state = replace(
        _note_height(state, ev),
        user_in_space=in_space,
        user_approaching=ev.present and ev.approaching,
        await_user_leave=state.await_user_leave and in_space,
    )
    if state.phase is Phase.IDLE:
        return _maybe_invite(state, ev.t)
    if state.phase is Phase.INVITING:
        if not ev.present and state.settings.end_invite_on_user_gone:
            return _end_invite(state, ev.t, "user_gone")
        if rising:
            return _embrace(state, ev.t)
    return state, []


def _note_height(state: BehaviorState, ev: UserSeen) -> BehaviorState:
    """Keep the last few height estimates before the embrace (Eq. 1 is noisy: average 5)."""
    if state.phase not in (Phase.IDLE, Phase.INVITING):
        return state
    if not ev.present:
        return replace(state, heights=())
    if ev.height_m is None or not math.isfinite(ev.height_m):
        return state
    keep = state.settings.height_samples
    return replace(state, heights=(*state.heights, ev.height_m)[-keep:])


def _maybe_invite(state: BehaviorState, t: float) -> Out:
    if not (
        state.phase is Phase.IDLE
        and state.ready
        and state.user_in_space
        and not state.await_user_leave
        and not silent_services(state, t)
    ):
        return state, []
    # Consent is the user starting to walk in after the question, not walking in already.
    state = replace(state, user_approaching=True)
    state, changed = _goto(state, Phase.INVITING, t, "user_in_personal_space")
    return state, [ArmCommand(t, "invite"), Say(t, state.settings.invite_text), *changed]


def _embrace(state: BehaviorState, t: float) -> Out:
    height = sum(state.heights) / len(state.heights) if state.heights else None
    state, changed = _goto(state, Phase.CLOSING, t, "user_approaching")
    return state, [ArmCommand(t, "embrace", {"height_m": height}), *changed]


# ---------------------------------------------------------------------------------- contact


def _on_contact_on(state: BehaviorState, t: float, has_baseline: bool) -> Out:
    state = replace(
        state, contact=True, contact_off_since=None, baseline=state.baseline or has_baseline
    )
    if state.phase is Phase.EMBRACED and state.baseline:
        return _start_hug(state, t)
    return state, []


def _on_contact_off(state: BehaviorState, t: float) -> Out:
    state = replace(state, contact=False)
    if state.phase in HOLDING and state.settings.regrip_guard_s > 0:
        # Maybe a re-grip: release only if the hands stay off for the guard time.
        if state.contact_off_since is None:
            state = replace(state, contact_off_since=t)
        return state, []
    return _release(state, t, "contact_off")


def _start_hug(state: BehaviorState, t: float) -> Out:
    state = replace(state, last_input_t=t, hold_since=None, ignore_until=None, gesture=None)
    return _goto(state, Phase.HUGGING, t, "baseline_taken")


def _on_stale(state: BehaviorState, t: float, which: str) -> Out:
    if state.phase in HOLDING:
        return _release(state, t, f"stale:{which}")
    return state, []


# --------------------------------------------------------------------------------- the arms


def _on_arm(state: BehaviorState, ev: ArmEvent) -> Out:
    t = ev.t
    match ev.kind:
        case "released":
            return _arms_released(state, t, str(ev.detail.get("reason", "arm")))
        case "at_rest":
            return _at_rest(replace(state, arms_ok=True), t)
        case "fault":
            return _arm_fault(replace(state, arms_ok=False), t)
        case "refused":
            return _arm_refused(state, t)
        case "closed" if state.phase is Phase.CLOSING:
            if state.baseline:
                return _start_hug(state, t)
            return _goto(state, Phase.EMBRACED, t, "arms_closed")
        case _:
            return state, []


def _arms_released(state: BehaviorState, t: float, reason: str) -> Out:
    """The arms report they are open. Unless this confirms our own release, echo a release
    command so every part agrees the hug is over (the arms answer a release with 'command')."""
    if reason == "command" and state.phase in (Phase.IDLE, Phase.FAULT, Phase.INVITING):
        return state, []  # a late answer to an earlier release: nothing is held
    own = reason == "command" and state.phase is Phase.RELEASING
    cmds: list[Command] = [] if own else [ArmCommand(t, "release", {"reason": reason})]
    if state.phase in (Phase.IDLE, Phase.FAULT):
        return state, cmds
    return _opened(state, t, f"released:{reason}", cmds)


def _at_rest(state: BehaviorState, t: float) -> Out:
    if state.phase is Phase.RELEASING:
        return _opened(state, t, "arms_at_rest", [])
    if state.phase is Phase.FAULT:
        return _no_pending_release(state), []  # open and down: no more retries needed
    return state, []


def _arm_fault(state: BehaviorState, t: float) -> Out:
    """An arm fault; already in FAULT, release again until the arms report at_rest (a
    faulted arm parks until it gets a release or a rest)."""
    if state.phase is not Phase.FAULT:
        return _fault(state, t, "arm_fault")
    if state.release_sent is not None:
        return state, []
    state = _pending_release(state, t, "arm_fault")
    return state, [ArmCommand(t, "release", {"reason": "arm_fault"})]


def _opened(state: BehaviorState, t: float, reason: str, cmds: list[Command]) -> Out:
    state = replace(_no_pending_release(_clear_hug(state)), await_user_leave=True)
    state, changed = _goto(state, Phase.IDLE, t, reason)
    return state, cmds + changed


def _arm_refused(state: BehaviorState, t: float) -> Out:
    if state.phase is Phase.INVITING:
        return _end_invite(state, t, "arm_refused")
    if state.phase in (Phase.CLOSING, Phase.EMBRACED):
        return _release(state, t, "arm_refused")
    return state, []


# --------------------------------------------------------------------------------- gestures


def _on_gesture(state: BehaviorState, t: float, label: Gesture) -> Out:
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
    state, decision = _decide(state, t, label, (), "discrete")
    return _start_discrete(state, t, decision)


def _decide(
    state: BehaviorState,
    t: float,
    action: Gesture,
    exclude: tuple[Gesture, ...],
    mode: DecisionMode,
) -> tuple[BehaviorState, Decision]:
    rng = random.Random(f"{state.seed}:{state.draws}")
    d = eq3.draw(state.model, action, rng, exclude)
    decision = Decision(t, action, d.probabilities, d.u, d.gesture, d.excluded, mode, state.draws)
    return replace(state, draws=state.draws + 1), decision


def _start_discrete(state: BehaviorState, t: float, decision: Decision) -> Out:
    """A fixed-length gesture (a drawn hold = keep still), then ignore detections a while."""
    cmds: list[Command] = [decision]
    if decision.chosen != HOLD:
        cmds.append(ArmCommand(t, "gesture", {"gesture": decision.chosen}))
    state = replace(
        state,
        ignore_until=t + state.settings.ignore_s,
        gesture=decision.chosen,
        hold_since=None,
    )
    reason = f"{decision.mode}:{decision.trigger_action}->{decision.chosen}"
    if state.phase is Phase.HUGGING:
        state, changed = _goto(state, Phase.ROBOT_GESTURE, t, reason)
        cmds += changed
    return state, cmds


def _answer_squeeze(state: BehaviorState, t: float) -> Out:
    state, decision = _decide(state, t, SQUEEZE, (), "modal")
    if decision.chosen != SQUEEZE:
        return _start_discrete(state, t, decision)
    state, changed = _goto(state, Phase.SQUEEZING, t, "modal:squeeze->squeeze")
    return state, [decision, ArmCommand(t, "squeeze_start"), *changed]


def _while_squeezing(state: BehaviorState, t: float, label: Gesture) -> Out:
    """Hold the squeeze while squeezes come; stop on hold; layer rub/pat answers on top."""
    if label == SQUEEZE:
        return state, []
    if label == HOLD:
        state = replace(state, hold_since=t)
        state, changed = _goto(state, Phase.HUGGING, t, "user_stopped_squeezing")
        return state, [ArmCommand(t, "squeeze_stop"), *changed]
    state, decision = _decide(state, t, label, (SQUEEZE,), "layered")
    return _start_discrete(state, t, decision)


def _on_hold(state: BehaviorState, t: float) -> Out:
    """Passive: after a run of hold detections, act proactively (a drawn hold = not this time)."""
    if state.hold_since is None:
        return replace(state, hold_since=t), []
    if t < state.hold_since + state.settings.proactive_hold_s:
        return state, []
    state, decision = _decide(state, t, HOLD, (), "proactive")
    if decision.chosen == HOLD:
        return replace(state, hold_since=t), [decision]
    return _start_discrete(state, t, decision)


# ------------------------------------------------------------------------------ wizard of oz


def _on_wizard(state: BehaviorState, ev: WizardTrigger) -> Out:
    """Carry out an operator's request if it is safe now; otherwise say why not. A release is
    taken in any mode: the operator can always let the person go."""
    state, out = _wizard_outcome(state, ev)
    if not any(isinstance(c, Answer) for c in out):
        out = [*out, Answer(ev.t, ev.action, True)]
    return state, out


def _wizard_outcome(state: BehaviorState, ev: WizardTrigger) -> Out:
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
    return _start_discrete(state, t, decision)


def _wizard_decision(
    state: BehaviorState, t: float, chosen: Gesture
) -> tuple[BehaviorState, Decision]:
    """The operator's choice as a decision record: all the mass on ``chosen``, draw 0, so the
    record replays like any other (``eq3.choose(probabilities, draw) == chosen``)."""
    probs: dict[Gesture, float] = {g: float(g == chosen) for g in eq3.GESTURES}
    decision = Decision(t, state.last_action, probs, 0.0, chosen, (), "wizard", state.draws)
    return replace(state, draws=state.draws + 1), decision


def _wizard_release(state: BehaviorState, t: float) -> Out:
    """Always carried out: an invitation ends, anything else gets the arms' release (which
    ``_release`` sends in every phase, so arms believed open are told again)."""
    if state.phase is Phase.INVITING:
        return _end_invite(state, t, "wizard")
    held = state.phase in HOLDING or state.phase is Phase.RELEASING
    note = "" if held else f"nothing was held (state {state.phase}); the arms are told to open"
    state, out = _release(state, t, "wizard")
    return state, [*out, Answer(t, "release", True, note)]


def _wizard_squeeze_start(state: BehaviorState, t: float) -> Out:
    if state.phase is Phase.SQUEEZING:
        return state, [_refuse(t, "squeeze_start", "already squeezing")]
    state, decision = _wizard_decision(state, t, SQUEEZE)
    state, changed = _goto(state, Phase.SQUEEZING, t, "wizard:squeeze_start")
    return state, [decision, ArmCommand(t, "squeeze_start"), *changed]


def _wizard_squeeze_stop(state: BehaviorState, t: float) -> Out:
    if state.phase is not Phase.SQUEEZING:
        return state, [_refuse(t, "squeeze_stop", "not squeezing")]
    state, changed = _goto(state, Phase.HUGGING, t, "wizard:squeeze_stop")
    return state, [ArmCommand(t, "squeeze_stop"), *changed]


# -------------------------------------------------------------------------- a stateful holder


class Behavior:
    """Holds the current state for a shell: ``commands = behavior.handle(event)``. Still no I/O."""

    def __init__(
        self,
        model: ResponseModel,
        settings: BehaviorSettings | None = None,
        seed: int = 0,
        t: float = 0.0,
    ) -> None:
        self.state = initial_state(model, settings, seed, t)

    def handle(self, event: Event) -> tuple[Command, ...]:
        self.state, commands = step(self.state, event)
        return commands
