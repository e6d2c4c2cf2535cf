"""What the hug state machine remembers between steps (:class:`HugMemory`, a value replaced
on every step), how a fresh one starts, and the small moves every rule shares: changing phase
and forgetting a hug.

Randomness lives here too, as a value: the generator state is ``(seed, draws)``, and decision
number n uses ``random.Random(f"{seed}:{n}")`` (``gestures.decide``), so a run is reproducible
from the seed and every Decision names its index and uniform draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from services.behavior.approach import Approach
from services.behavior.eq3 import HOLD, Gesture, ResponseModel
from services.behavior.outputs import Command, StateChanged
from services.behavior.phases import Phase
from services.behavior.rules import HugRules


@dataclass(frozen=True)
class HugMemory:
    """Everything the machine knows; a value, replaced on every step.

    ``await_user_leave`` starts true: a behavior that (re)starts must not invite the person it
    may just have released until its personal space has been seen empty once. ``release_sent``
    is when an outstanding release was last sent (None: none outstanding), ``release_retries``
    how often it was re-sent. ``status_seen`` holds (service, last status time) for
    ``hold_needs``. ``arms_ok`` is false from an arm ``fault`` until the arms report ``at_rest``.
    ``track_id`` is the track vision attended last; ``approach`` its walk since the invitation
    (consent rules only); ``lost_at_chest``: vision lost that track while closing on it at the
    chest (``approach.arrived``) and has seen nobody since.
    """

    model: ResponseModel = field(repr=False)
    settings: HugRules = field(repr=False)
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
    track_id: int | None = None
    lost_at_chest: bool = False
    approach: Approach | None = None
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
    settings: HugRules | None = None,
    seed: int = 0,
    t: float = 0.0,
) -> HugMemory:
    """Idle, waiting for ServicesReady and for its personal space to be seen empty once.
    ``settings`` left out: the default :class:`HugRules`."""
    return HugMemory(model=model, settings=settings or HugRules(), seed=seed, since=t)


Out = tuple[HugMemory, list[Command]]
"""What every rule returns: the new memory and the commands of this step so far."""


def goto(state: HugMemory, phase: Phase, t: float, reason: str) -> Out:
    if phase is state.phase:
        return state, []
    return replace(state, phase=phase, since=t), [StateChanged(t, phase, reason)]


def clear_hug(state: HugMemory) -> HugMemory:
    """Forget the hug (baseline, timers, gesture, heights): it is over."""
    return replace(
        state,
        baseline=False,
        contact_off_since=None,
        last_input_t=None,
        ignore_until=None,
        gesture=None,
        hold_since=None,
        heights=(),
        approach=None,
        last_action=HOLD,
    )


def silent_services(state: HugMemory, t: float) -> tuple[str, ...]:
    """The services of ``hold_needs`` seen once and silent since: their status for more than
    ``status_stale_s``, or their heartbeat (those that send one) for ``heartbeat_stale_s``."""
    out = []
    for seen, limit in (
        (dict(state.status_seen), state.settings.status_stale_s),
        (dict(state.heartbeat_seen), state.settings.heartbeat_stale_s),
    ):
        out += [n for n in state.settings.hold_needs if n in seen and t > seen[n] + limit]
    return tuple(dict.fromkeys(out))
