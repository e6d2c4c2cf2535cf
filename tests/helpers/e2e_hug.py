"""One visitor's hug as the bus told it: the world's truth and every message of the robot.

``HugLog`` listens to a whole ``huggiebot sim`` run (sim/truth, perception/gesture,
behavior/decision and behavior/state, arms/command and arms/event, vision/user) and cuts it
into ``Hug`` records, one per visitor, from their arrival to the next visitor (or the moment
asked). Everything is kept with its own ``t`` (Unix time on this machine: the chest samples'
clock, the behavior's message time and the services' wall clock all count on it), so the
rules in ``e2e_rules`` judge what happened in the order it happened.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from common.keys import Keys
from common.messages import (
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    ContactEvent,
    GestureEstimate,
    SimTruth,
    UserObservation,
)
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import wait_until

FREE_HOLD_S = 0.3
"""No arm touching for this long counts as free (one contact-free reading may be a bounce)."""


@dataclass(frozen=True)
class Touch:
    """From ``since`` on, the visitor's hands do ``action`` (sim/world.py TouchTruth)."""

    since: float
    action: str
    contact: bool


@dataclass
class Hug:
    """Visitor ``number`` from their arrival to the next one's (or to the cut)."""

    number: int
    start: float
    end: float
    stages: list[tuple[float, str]] = field(default_factory=list)
    leans_back: bool = False
    wish_t: float | None = None
    touches: list[Touch] = field(default_factory=list)
    arms: list[tuple[float, bool]] = field(default_factory=list)
    """(t, an arm touches the torso), 50 Hz, from the arm simulator's contacts."""
    estimates: list[GestureEstimate] = field(default_factory=list)
    decisions: list[BehaviorDecision] = field(default_factory=list)
    states: list[BehaviorState] = field(default_factory=list)
    commands: list[ArmCommand] = field(default_factory=list)
    events: list[ArmEvent] = field(default_factory=list)
    users: list[UserObservation] = field(default_factory=list)
    contacts: list[ContactEvent] = field(default_factory=list)

    @property
    def embraced(self) -> bool:
        return any(stage == "hugging" for _, stage in self.stages)

    def first(self, kind: str, after: float = 0.0) -> ArmEvent | None:
        return next((e for e in self.events if e.kind == kind and e.t >= after), None)

    def contact_off_spans(self) -> list[tuple[float, float]]:
        """Perception's contact-off stretches (its ContactEvents), during which the behavior
        drops gesture estimates."""
        spans, off = [], None
        for c in self.contacts:
            if not c.on and off is None:
                off = c.t
            elif c.on and off is not None:
                spans.append((off, c.t))
                off = None
        if off is not None:
            spans.append((off, self.end))
        return spans

    def hands_off(self) -> float | None:
        """When the hands left the back for good: the last change to no contact, with no
        contact after it."""
        last_on = max((i for i, c in enumerate(self.touches) if c.contact), default=None)
        if last_on is None or last_on + 1 >= len(self.touches):
            return None
        return self.touches[last_on + 1].since

    def free_after(self, since_t: float) -> float | None:
        """Seconds from ``since_t`` to the first moment no arm touched the person for
        ``FREE_HOLD_S``, from the simulator's contacts; None if they never were."""
        run_start: float | None = None
        for t, touching in self.arms:
            if t <= since_t:
                continue
            if touching:
                run_start = None
            elif run_start is None:
                run_start = t
            elif t - run_start >= FREE_HOLD_S:
                return max(0.0, run_start - since_t)
        return None

    def story(self) -> str:
        """What happened, in order, for a failure message."""
        rows: list[tuple[float, str]] = [(t, f"world: {s}") for t, s in self.stages]
        rows += [(c.since, f"hands: {c.action}") for c in self.touches]
        rows += [(d.t, f"decision {d.mode}: {d.trigger} -> {d.chosen}") for d in self.decisions]
        rows += [(s.t, f"behavior {s.state} ({s.reason})") for s in self.states]
        rows += [(c.t, f"perception: contact {_contact(c)}") for c in self.contacts]
        rows += [(c.t, f"command {c.kind} {dict(c.params)}") for c in self.commands]
        rows += [(e.t, f"arms {e.kind} {_short(e.detail)}") for e in self.events]
        felt = [
            e
            for i, e in enumerate(self.estimates)
            if i == 0 or e.label != self.estimates[i - 1].label
        ]
        rows += [(e.t, f"felt {e.label}") for e in felt]
        return "\n".join(f"  {t - self.start:7.2f} s  {text}" for t, text in sorted(rows))


def _contact(c: ContactEvent) -> str:
    if not c.on:
        return "off"
    return "on, baseline taken" if c.baseline_pa is not None else "on (taking a baseline)"


def _short(detail: Mapping[str, object]) -> dict[str, object]:
    keep = ("reason", "asked", "gesture", "modal", "interrupted", "by")
    return {k: v for k, v in detail.items() if k in keep}


class HugLog:
    """Every message of a run that the rules need, cut into hugs on demand."""

    def __init__(self, port: int, keys: Keys, tail: Callable[[], str]) -> None:
        self.tail = tail
        self.truth = Probe(port, keys.sim_truth, SimTruth)
        self.estimates = Probe(port, keys.perception_gesture, GestureEstimate)
        self.decisions = Probe(port, keys.behavior_decision, BehaviorDecision)
        self.states = Probe(port, keys.behavior_state, BehaviorState)
        self.commands = Probe(port, keys.arms_command, ArmCommand)
        self.events = Probe(port, keys.arms_event, ArmEvent)
        self.users = Probe(port, keys.vision_user, UserObservation)
        self.contacts = Probe(port, keys.perception_contact, ContactEvent)

    def close(self) -> None:
        for probe in (
            self.truth,
            self.estimates,
            self.decisions,
            self.states,
            self.commands,
            self.events,
            self.users,
            self.contacts,
        ):
            probe.close()

    def visitors(self) -> list[tuple[float, dict[str, object]]]:
        return [(m.t, dict(m.fields)) for m in self.truth.snapshot() if m.label == "visitor"]

    def latest_visitor(self) -> dict[str, object]:
        seen = self.visitors()
        return seen[-1][1] if seen else {}

    def wait_over(self, number: int, timeout: float) -> Hug:
        """Wait until visitor ``number`` has gone (a later visitor, or nobody after them, is
        seen) and return their hug."""

        def gone() -> bool:
            seen = [int(str(f.get("visitor") or 0)) for _, f in self.visitors()]
            if number not in seen:
                return False
            after = seen[len(seen) - 1 - seen[::-1].index(number) :]
            return any(n != number for n in after)

        try:
            wait_until(gone, timeout, poll=0.2)
        except AssertionError:
            raise AssertionError(
                f"visitor {number} was not done within {timeout} s; the world says "
                f"{self.latest_visitor()}\n{self.tail()[-4000:]}"
            ) from None
        return self.hug(number)

    def hug(self, number: int) -> Hug:
        """Visitor ``number``'s record, from the messages heard so far."""
        mine = [(t, f) for t, f in self.visitors() if int(str(f.get("visitor") or 0)) == number]
        assert mine, f"visitor {number} never came"
        start = mine[0][0]
        later = [t for t, f in self.visitors() if t > mine[-1][0]]
        end = later[0] if later else time.time()
        hug = Hug(number, start, end)
        for t, f in mine:
            stage = str(f.get("stage"))
            if not hug.stages or hug.stages[-1][1] != stage:
                hug.stages.append((t, stage))
            hug.leans_back = bool(f.get("leans_back"))
            wish = f.get("wish_t")
            if stage == "hugging" and isinstance(wish, float):
                hug.wish_t = wish
        seen: set[tuple[float, str]] = set()
        for m in self.truth.snapshot():
            inside = start <= m.t <= end
            if m.label == "arms" and inside:
                hug.arms.append((m.t, int(str(m.fields.get("touches") or 0)) > 0))
            elif m.label == "touch" and int(str(m.fields.get("visitor") or 0)) == number:
                since, action = float(str(m.fields["since"])), str(m.fields["action"])
                if (since, action) not in seen:
                    seen.add((since, action))
                    hug.touches.append(Touch(since, action, bool(m.fields.get("contact"))))
        hug.touches.sort(key=lambda c: c.since)
        hug.estimates = [m for m in self.estimates.snapshot() if start <= m.t <= end]
        hug.decisions = [m for m in self.decisions.snapshot() if start <= m.t <= end]
        hug.states = [m for m in self.states.snapshot() if start <= m.t <= end]
        hug.commands = [m for m in self.commands.snapshot() if start <= m.t <= end]
        hug.events = [m for m in self.events.snapshot() if start <= m.t <= end]
        hug.users = [m for m in self.users.snapshot() if start <= m.t <= end]
        hug.contacts = [m for m in self.contacts.snapshot() if start <= m.t <= end]
        for items in (
            hug.estimates,
            hug.decisions,
            hug.states,
            hug.commands,
            hug.events,
            hug.contacts,
        ):
            items.sort(key=lambda m: (m.t, m.seq))
        return hug
