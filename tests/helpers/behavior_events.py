"""Random event streams for the behavior core's property tests (hypothesis strategies).

:func:`stamped` gives any event strategy increasing times; :func:`hug_events` is everything a
hug can hear, :func:`operator_events` what an operator and a perception stream send in
Wizard-of-Oz mode.
"""

from __future__ import annotations

from dataclasses import replace

from hypothesis import strategies as st

from common.messages import ARM_EVENT_KINDS
from services.behavior.core import (
    WIZARD_ACTIONS,
    ArmsReport,
    ContactOff,
    ContactOn,
    Event,
    GestureDetected,
    ServiceLost,
    ServicesReady,
    StaleInput,
    StatusSeen,
    Tick,
    UserGone,
    UserSeen,
    WizardTrigger,
)
from services.behavior.eq3 import GESTURES


def stamped(
    events: st.SearchStrategy[Event], t0: float, max_gap_s: float, max_size: int
) -> st.SearchStrategy[list[Event]]:
    """Lists of up to ``max_size`` events at times from ``t0`` on, each gap 0-``max_gap_s``."""
    pairs = st.lists(st.tuples(st.floats(0.0, max_gap_s), events), max_size=max_size)

    def stamp(items: list[tuple[float, Event]]) -> list[Event]:
        out: list[Event] = []
        t = t0
        for gap, ev in items:
            t += gap
            out.append(replace(ev, t=t))
        return out

    return pairs.map(stamp)


def hug_events(t0: float) -> st.SearchStrategy[list[Event]]:
    """Every kind of event, the everyday ones six times as often as the rare ones."""
    labels = st.sampled_from(GESTURES)
    reasons = st.sampled_from(["command", "torque"])
    height = st.none() | st.floats(1.2, 2.1)
    rare = st.one_of(
        st.builds(lambda: ServicesReady(0.0)),
        st.builds(lambda n: ServiceLost(0.0, n), st.sampled_from(["arms", "perception"])),
        st.builds(lambda w: StaleInput(0.0, w), st.sampled_from(["chest", "perception"])),
        st.builds(lambda n: StatusSeen(0.0, n), st.sampled_from(["sensor", "arms", "vision"])),
        st.builds(
            lambda k, r: ArmsReport(0.0, k, {"reason": r}),
            st.sampled_from(ARM_EVENT_KINDS),
            reasons,
        ),
    )
    user = st.builds(
        lambda p, a, s, h: UserSeen(0.0, p, 1.0, h, a, s),
        st.booleans(), st.booleans(), st.booleans(), height,
    )  # fmt: skip
    everyday = st.one_of(
        user,
        st.builds(lambda: UserGone(0.0)),
        st.builds(lambda b: ContactOn(0.0, b), st.booleans()),
        st.builds(lambda: ContactOff(0.0)),
        st.builds(lambda g: GestureDetected(0.0, g), labels),
        st.builds(lambda g: GestureDetected(0.0, g), labels),
        st.builds(lambda: ArmsReport(0.0, "closed")),
        st.builds(lambda: Tick(0.0)),
    )
    return stamped(st.one_of(*[everyday] * 6, rare), t0, max_gap_s=1.5, max_size=40)


def operator_events(t0: float) -> st.SearchStrategy[list[Event]]:
    """Operator requests (as often as all the rest), detections, contact-off and Ticks."""
    actions = st.sampled_from(WIZARD_ACTIONS)
    request = st.builds(lambda a: WizardTrigger(0.0, a), actions)
    event: st.SearchStrategy[Event] = st.one_of(
        request,
        request,
        st.builds(lambda g: GestureDetected(0.0, g), st.sampled_from(GESTURES)),
        st.builds(lambda: ContactOff(0.0)),
        st.builds(lambda: Tick(0.0)),
    )
    return stamped(event, t0, max_gap_s=1.2, max_size=30)
