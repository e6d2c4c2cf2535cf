"""The hug state machine: timestamped events in, commands out.

Long on purpose: the tests follow the state diagram from invitation to release and fault, so
that each transition's test stands beside its neighbours'; the shared stand-ins live in
tests/helpers (behavior_events, behavior_script), and tests/unit/test_safety_rules_are_tested.py
names the tests here that guard each behavior rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.behavior import eq3
from services.behavior.core import (
    HOLDING,
    IN_HUG,
    INVITE_TEXT,
    ArmsReport,
    Behavior,
    Command,
    ContactOff,
    ContactOn,
    Event,
    GestureDetected,
    HeartbeatSeen,
    HugMemory,
    HugRules,
    MoveArms,
    Phase,
    Say,
    ServiceLost,
    ServicesReady,
    StaleInput,
    StateChanged,
    StatusSeen,
    Tick,
    UserGone,
    initial_state,
    silent_services,
    step,
)
from services.behavior.eq3 import Gesture
from tests.helpers.behavior_events import hug_events
from tests.helpers.behavior_script import (
    APPROACH,
    BASELINE,
    CLOSED,
    EMPTY,
    HEIGHTS,
    HUG_T,
    INVITE,
    ONLY_HOLD,
    ONLY_RUB,
    ONLY_SQUEEZE,
    PAPER,
    SCRIPT,
    SQUEEZER,
    arm,
    decisions,
    detections,
    feed,
    hugging,
    model_with,
    phases,
    reach,
    released,
    seen,
)

pytestmark = pytest.mark.unit

ONLY_PAT = (0.0, 0.0, 10.0, 0.0)
GUARD0 = HugRules(regrip_guard_s=0.0)
NO_STALE = HugRules(stale_after_s=0.0)


# ------------------------------------------------------------------------------ happy path


def test_happy_path_invite_approach_close_baseline_hug() -> None:
    state = initial_state(PAPER, seed=1)
    state, cmds = feed(state, [ServicesReady(0.0), EMPTY])
    assert cmds == ()
    state, cmds = step(state, seen(1.0, height_m=HEIGHTS[0], distance_m=2.5))
    assert list(cmds) == [
        MoveArms(1.0, "invite"),
        Say(1.0, INVITE_TEXT),
        StateChanged(1.0, Phase.INVITING, "user_in_personal_space"),
    ]
    assert INVITE_TEXT == "Can I have a hug, please?"
    state, cmds = feed(state, INVITE[3:])
    assert cmds == ()  # standing still: the robot waits, as long as it takes
    state, cmds = step(state, APPROACH[0])
    assert state.phase is Phase.CLOSING
    [embrace] = arm(cmds)
    assert embrace.kind == "embrace"
    height = embrace.params["height_m"]
    assert isinstance(height, float)
    assert math.isclose(height, sum((*HEIGHTS, 1.69)[-5:]) / 5)  # the last 5 estimates
    state, cmds = step(state, CLOSED[0])
    assert phases(cmds) == [Phase.EMBRACED]
    state, cmds = step(state, BASELINE[0])
    assert cmds == ()  # contact, but no baseline yet
    state, cmds = step(state, BASELINE[1])
    assert phases(cmds) == [Phase.HUGGING]
    assert not arm(cmds)


def test_no_invitation_until_every_service_is_ready() -> None:
    state, cmds = feed(initial_state(PAPER), [EMPTY, seen(1.0), seen(1.5)])
    assert state.phase is Phase.IDLE and not arm(cmds)
    state, cmds = step(state, ServicesReady(2.0))
    assert arm(cmds) == [MoveArms(2.0, "invite")]


def test_no_invitation_outside_personal_space() -> None:
    state, cmds = feed(initial_state(PAPER), [ServicesReady(0), seen(1.0, in_personal_space=False)])
    assert state.phase is Phase.IDLE and cmds == ()


def test_paper_mode_closing_needs_the_user_to_start_walking_in_after_the_question() -> None:
    """v3.0's consent: already walking when invited is not an answer; starting to walk in is
    (the consent rules replace this: tests/unit/test_behavior_consent.py)."""
    start = initial_state(PAPER, HugRules.paper())
    state, _ = feed(start, [ServicesReady(0), EMPTY, seen(1.0, approaching=True)])
    assert state.phase is Phase.INVITING
    state, cmds = step(state, seen(1.2, approaching=True))
    assert state.phase is Phase.INVITING and not arm(cmds)
    state, _ = step(state, seen(1.4, approaching=False))
    state, cmds = step(state, seen(1.6, approaching=True))
    assert state.phase is Phase.CLOSING and arm(cmds, "embrace")


def test_contact_before_the_arms_close_goes_straight_to_hugging() -> None:
    state, _ = feed(initial_state(PAPER), [*INVITE, *APPROACH, ContactOn(3.0, has_baseline=True)])
    assert state.phase is Phase.CLOSING
    state, cmds = step(state, ArmsReport(6.0, "closed"))
    assert phases(cmds) == [Phase.HUGGING]


# ----------------------------------------------------------------------- discrete gestures


def test_discrete_response_then_ignore_window() -> None:
    model = model_with(rub=ONLY_PAT)
    state = hugging(model=model)
    t0 = HUG_T + 0.2
    state, cmds = step(state, GestureDetected(t0, "rub"))
    [d] = decisions(cmds)
    assert (d.trigger_action, d.mode, d.excluded, d.index) == ("rub", "discrete", (), 0)
    assert d.probabilities == model.probabilities("rub") and d.chosen == "pat"
    assert state.phase is Phase.ROBOT_GESTURE
    assert arm(cmds) == [MoveArms(t0, "gesture", {"gesture": "pat"})]
    # Successive windows of the same long rub (and a pat) are ignored up to 2.4 s ...
    state, cmds = feed(state, detections("rub", t0 + 0.2, t0 + 2.2))
    state, more = step(state, GestureDetected(t0 + 2.4, "pat"))
    assert decisions(cmds + more) == [] and not arm(cmds + more)
    # ... and answered again at 2.6 s.
    state, cmds = step(state, GestureDetected(t0 + 2.6, "rub"))
    assert phases(cmds)[0] is Phase.HUGGING
    [d2] = decisions(cmds)
    assert d2.index == 1 and d2.t == t0 + 2.6


def test_ignore_window_is_configurable() -> None:
    state = hugging(HugRules(ignore_s=1.0))
    state, _ = step(state, GestureDetected(HUG_T + 0.2, "pat"))
    state, cmds = feed(state, detections("pat", HUG_T + 0.4, HUG_T + 1.2))
    assert len(decisions(cmds)) == 1


def test_window_ends_on_tick() -> None:
    state, _ = step(hugging(NO_STALE), GestureDetected(HUG_T + 0.2, "rub"))
    state, cmds = feed(state, [Tick(HUG_T + 0.2 + t) for t in (0.5, 1.0, 1.5, 2.0, 2.5)])
    assert phases(cmds) == [Phase.HUGGING]
    assert state.ignore_until is None


def test_drawn_hold_means_no_motion_but_still_a_window() -> None:
    state = hugging(model=model_with(rub=ONLY_HOLD))
    state, cmds = step(state, GestureDetected(HUG_T + 0.2, "rub"))
    assert decisions(cmds)[0].chosen == "hold"
    assert not arm(cmds)
    state, cmds = step(state, GestureDetected(HUG_T + 1.0, "rub"))
    assert cmds == ()


def test_squeeze_answered_with_rub_is_a_discrete_gesture() -> None:
    state = hugging(model=model_with(squeeze=ONLY_RUB))
    state, cmds = step(state, GestureDetected(HUG_T + 0.2, "squeeze"))
    assert state.phase is Phase.ROBOT_GESTURE
    assert arm(cmds) == [MoveArms(HUG_T + 0.2, "gesture", {"gesture": "rub"})]
    assert decisions(cmds)[0].mode == "modal"


def test_rub_answered_with_squeeze_is_fixed_length() -> None:
    state = hugging(model=model_with(rub=ONLY_SQUEEZE))
    state, cmds = step(state, GestureDetected(HUG_T + 0.2, "rub"))
    assert arm(cmds) == [MoveArms(HUG_T + 0.2, "gesture", {"gesture": "squeeze"})]
    assert state.phase is Phase.ROBOT_GESTURE


# -------------------------------------------------------------------------- modal squeeze


def test_squeeze_is_held_while_the_user_squeezes_and_stops_on_hold() -> None:
    state = hugging(model=SQUEEZER)
    t0 = HUG_T + 0.2
    state, cmds = step(state, GestureDetected(t0, "squeeze"))
    assert decisions(cmds)[0].mode == "modal"
    assert arm(cmds) == [MoveArms(t0, "squeeze_start")]
    assert state.phase is Phase.SQUEEZING
    # Held for as long as the user squeezes (here 8 s): never a timed, blocking squeeze.
    state, cmds = feed(state, detections("squeeze", t0 + 0.2, t0 + 8.0))
    assert cmds == () and state.phase is Phase.SQUEEZING
    state, cmds = step(state, GestureDetected(t0 + 8.2, "hold"))
    assert arm(cmds) == [MoveArms(t0 + 8.2, "squeeze_stop")]
    assert phases(cmds) == [Phase.HUGGING]


def test_release_during_a_squeeze_is_immediate() -> None:
    state, _ = feed(hugging(GUARD0, SQUEEZER), detections("squeeze", HUG_T + 0.2, HUG_T + 3.0))
    assert state.phase is Phase.SQUEEZING
    state, cmds = step(state, ContactOff(HUG_T + 3.1))
    assert released(cmds) and state.phase is Phase.RELEASING


@pytest.mark.parametrize("label", ["rub", "pat"])
def test_rub_or_pat_while_squeezing_never_draws_squeeze(label: Gesture) -> None:
    expected = PAPER.probabilities(label, ("squeeze",))
    chosen = set()
    for seed in range(200):
        state = reach(Phase.SQUEEZING, model=SQUEEZER, seed=seed)
        state, cmds = step(state, GestureDetected(HUG_T + 0.6, label))
        [d] = decisions(cmds)
        assert d.mode == "layered" and d.excluded == ("squeeze",)
        assert d.probabilities == expected and d.chosen != "squeeze"
        assert not arm(cmds, "squeeze_stop") and not arm(cmds, "squeeze_start")
        assert all(c.params["gesture"] != "squeeze" for c in arm(cmds, "gesture"))
        assert state.phase is Phase.SQUEEZING
        chosen.add(d.chosen)
    assert chosen >= {"rub", "pat"}


def test_layered_gesture_has_its_window_and_the_squeeze_goes_on() -> None:
    model = model_with(squeeze=ONLY_SQUEEZE, pat=ONLY_RUB)
    state = reach(Phase.SQUEEZING, model=model)
    state, cmds = step(state, GestureDetected(HUG_T + 0.4, "pat"))
    assert arm(cmds) == [MoveArms(HUG_T + 0.4, "gesture", {"gesture": "rub"})]
    state, cmds = feed(state, detections("pat", HUG_T + 0.6, HUG_T + 2.8))
    assert cmds == () and state.phase is Phase.SQUEEZING
    state, cmds = step(state, GestureDetected(HUG_T + 3.0, "hold"))
    assert arm(cmds, "squeeze_stop") and state.phase is Phase.HUGGING


# ------------------------------------------------------------------------------- proactive


def test_continuous_hold_gives_a_proactive_draw_from_the_hold_row() -> None:
    state = hugging(model=model_with(hold=ONLY_RUB))
    t0 = HUG_T + 0.2
    state, cmds = feed(state, detections("hold", t0, t0 + 1.4))
    assert cmds == ()
    state, cmds = step(state, GestureDetected(t0 + 1.6, "hold"))
    [d] = decisions(cmds)
    assert (d.trigger_action, d.mode, d.chosen) == ("hold", "proactive", "rub")
    assert arm(cmds) == [MoveArms(t0 + 1.6, "gesture", {"gesture": "rub"})]


def test_proactive_draws_use_the_papers_hold_row() -> None:
    _, cmds = feed(hugging(), detections("hold", HUG_T + 0.2, HUG_T + 1.8))
    [d] = decisions(cmds)
    assert d.probabilities == PAPER.probabilities("hold")


def test_proactive_squeeze_is_a_fixed_length_gesture() -> None:
    state = hugging(model=model_with(hold=ONLY_SQUEEZE))
    state, cmds = feed(state, detections("hold", HUG_T + 0.2, HUG_T + 1.8))
    assert arm(cmds) == [MoveArms(HUG_T + 1.8, "gesture", {"gesture": "squeeze"})]
    assert state.phase is Phase.ROBOT_GESTURE


def test_drawn_hold_restarts_the_hold_timer() -> None:
    state = hugging(model=model_with(hold=ONLY_HOLD))
    state, cmds = feed(state, detections("hold", HUG_T + 0.2, HUG_T + 6.8))
    times = [d.t for d in decisions(cmds)]
    assert times == pytest.approx([HUG_T + 1.8, HUG_T + 3.4, HUG_T + 5.0, HUG_T + 6.6])
    assert not arm(cmds)


def test_an_active_gesture_breaks_the_hold_run() -> None:
    state = hugging(model=model_with(hold=ONLY_RUB, rub=ONLY_HOLD))
    events: list[Event] = [*detections("hold", HUG_T + 0.2, HUG_T + 1.0)]
    state, cmds = feed(state, events)
    state, cmds = feed(state, [GestureDetected(HUG_T + 1.2, "rub")])
    assert decisions(cmds)[0].trigger_action == "rub"
    state, cmds = feed(state, detections("rub", HUG_T + 1.4, HUG_T + 3.6))  # ignore window
    assert cmds == ()
    state, cmds = feed(state, detections("hold", HUG_T + 3.8, HUG_T + 5.2))
    assert decisions(cmds) == []  # the run restarted at 3.8 s: 1.4 s is not enough
    state, cmds = step(state, GestureDetected(HUG_T + 5.4, "hold"))
    assert decisions(cmds)[0].mode == "proactive"


# ---------------------------------------------------------------------------------- release

ALL_PHASES = list(Phase)
BEHAVIOR_HOLDS = [p for p in Phase if p is not Phase.STOPPED]
"""In STOPPED the arms' latched e-stop holds the arms open, and behavior sends nothing."""


@pytest.mark.parametrize("phase", BEHAVIOR_HOLDS)
def test_contact_off_releases_in_every_state(phase: Phase) -> None:
    state = reach(phase, GUARD0)
    t = HUG_T + 0.3
    state, cmds = step(state, ContactOff(t))
    assert arm(cmds, "release") == [MoveArms(t, "release", {"reason": "contact_off"})]
    assert state.phase in (Phase.RELEASING, Phase.IDLE, Phase.FAULT)


@pytest.mark.parametrize("phase", BEHAVIOR_HOLDS)
def test_torque_release_releases_in_every_state_despite_the_guard(phase: Phase) -> None:
    state = reach(phase, HugRules(regrip_guard_s=0.8))
    t = HUG_T + 0.3
    state, cmds = step(state, ArmsReport(t, "released", {"reason": "torque"}))
    assert arm(cmds) == [MoveArms(t, "release", {"reason": "torque"})]
    assert state.phase in (Phase.IDLE, Phase.FAULT)


def test_release_overrides_a_discrete_gesture() -> None:
    state, _ = step(hugging(GUARD0), GestureDetected(HUG_T + 0.2, "rub"))
    state, cmds = step(state, ContactOff(HUG_T + 0.5))
    assert released(cmds) and state.phase is Phase.RELEASING
    assert state.ignore_until is None


def test_after_a_release_wait_for_the_arms_and_for_the_user_to_leave() -> None:
    state, cmds = step(hugging(GUARD0), ContactOff(HUG_T + 1.0))
    assert phases(cmds) == [Phase.RELEASING]
    state, cmds = feed(state, [seen(HUG_T + 1.5), GestureDetected(HUG_T + 1.6, "squeeze")])
    assert cmds == ()
    state, cmds = step(state, ArmsReport(HUG_T + 3.0, "released", {"reason": "command"}))
    assert cmds == (StateChanged(HUG_T + 3.0, Phase.IDLE, "released:command"),)
    state, cmds = feed(state, [seen(HUG_T + 3.2), seen(HUG_T + 4.0)])
    assert cmds == ()  # the same user, still close: no new invitation
    state, cmds = feed(state, [seen(HUG_T + 5.0, in_personal_space=False), seen(HUG_T + 9.0)])
    assert arm(cmds) == [MoveArms(HUG_T + 9.0, "invite")]


def test_arms_at_rest_also_ends_a_release() -> None:
    state, _ = step(hugging(GUARD0), ContactOff(HUG_T + 1.0))
    state, cmds = step(state, ArmsReport(HUG_T + 3.0, "at_rest"))
    assert phases(cmds) == [Phase.IDLE] and not arm(cmds)


def test_a_late_release_answer_does_not_cancel_an_invitation() -> None:
    state = reach(Phase.INVITING)
    state, cmds = step(state, ArmsReport(2.0, "released", {"reason": "command"}))
    assert cmds == () and state.phase is Phase.INVITING


# --------------------------------------------------------------------------- re-grip guard


def test_short_contact_off_is_a_regrip() -> None:
    state = hugging(HugRules(regrip_guard_s=0.5, stale_after_s=0.0))
    t = HUG_T + 1.0
    state, cmds = feed(state, [ContactOff(t), Tick(t + 0.2), ContactOn(t + 0.4), Tick(t + 0.6)])
    assert not released(cmds) and state.phase is Phase.HUGGING
    state, cmds = feed(state, [Tick(t + 2.0)])
    assert not released(cmds)


def test_long_contact_off_releases_when_the_guard_ends() -> None:
    state = hugging(HugRules(regrip_guard_s=0.5))
    t = HUG_T + 1.0
    state, cmds = feed(state, [ContactOff(t), Tick(t + 0.25), Tick(t + 0.45)])
    assert cmds == ()
    state, cmds = step(state, Tick(t + 0.5))
    assert arm(cmds) == [MoveArms(t + 0.5, "release", {"reason": "contact_off"})]
    assert phases(cmds) == [Phase.RELEASING]


def test_guard_zero_is_the_papers_release_at_once() -> None:
    _, cmds = step(hugging(HugRules.paper()), ContactOff(HUG_T + 1.0))
    assert released(cmds)


def test_default_guard_is_a_short_fraction_of_a_second() -> None:
    assert 0.3 <= HugRules().regrip_guard_s <= 0.8
    assert HugRules.paper().regrip_guard_s == 0.0


def test_no_gestures_are_answered_while_the_hands_are_off() -> None:
    state, _ = step(hugging(), ContactOff(HUG_T + 1.0))
    state, cmds = step(state, GestureDetected(HUG_T + 1.2, "pat"))
    assert cmds == ()


def test_torque_release_is_never_delayed_by_the_guard() -> None:
    state, _ = step(hugging(HugRules(regrip_guard_s=0.8)), ContactOff(HUG_T + 1.0))
    state, cmds = step(state, ArmsReport(HUG_T + 1.1, "released", {"reason": "torque"}))
    assert released(cmds) and state.phase is Phase.IDLE


# ---------------------------------------------------------------------- invitation timeout


def test_invitation_times_out_and_waits_for_the_user_to_leave() -> None:
    state = reach(Phase.INVITING, HugRules(invite_timeout_s=30.0))
    state, cmds = feed(state, [seen(20.0), Tick(30.9)])
    assert cmds == ()
    state, cmds = step(state, Tick(31.0))
    assert arm(cmds) == [MoveArms(31.0, "rest", {"reason": "invite_timeout"})]
    assert phases(cmds) == [Phase.IDLE]
    state, cmds = feed(state, [seen(32.0), seen(40.0)])
    assert cmds == ()
    state, cmds = feed(state, [UserGone(41.0), seen(50.0)])
    assert arm(cmds, "invite")


def test_invitation_ends_when_the_user_leaves() -> None:
    state, cmds = step(reach(Phase.INVITING), UserGone(5.0))
    assert arm(cmds, "rest") and state.phase is Phase.IDLE


def test_paper_settings_wait_forever() -> None:
    state = reach(Phase.INVITING, HugRules.paper())
    state, cmds = feed(state, [UserGone(5.0), Tick(1000.0), seen(1001.0)])
    assert cmds == () and state.phase is Phase.INVITING


# -------------------------------------------------------------------------- stale and faults


def test_stale_perception_releases() -> None:
    state = hugging(HugRules(stale_after_s=1.0))
    state, cmds = feed(state, [GestureDetected(HUG_T + 0.2, "hold"), Tick(HUG_T + 1.2)])
    assert cmds == ()
    state, cmds = step(state, Tick(HUG_T + 1.25))
    assert arm(cmds) == [MoveArms(HUG_T + 1.25, "release", {"reason": "stale:perception"})]


@pytest.mark.parametrize("phase", sorted(IN_HUG))
def test_stale_perception_releases_in_every_phase_of_a_hug(phase: Phase) -> None:
    """Perception silent for stale_after_s lets go whatever the robot is doing: answering
    with a gesture of its own or squeezing back, not only hugging."""
    state = reach(phase, HugRules(stale_after_s=1.0))
    assert state.last_input_t is not None
    last = state.last_input_t
    state, cmds = step(state, Tick(last + 0.9))
    assert not [c for c in arm(cmds) if c.kind == "release"]
    state, cmds = step(state, Tick(last + 1.05))
    assert MoveArms(last + 1.05, "release", {"reason": "stale:perception"}) in arm(cmds)


@pytest.mark.parametrize("phase", sorted(HOLDING))
def test_stale_input_from_the_shell_releases_in_every_holding_phase(phase: Phase) -> None:
    """The shell's stale input (a bad chest board) lets go of anyone held, squeezed too."""
    state, cmds = step(reach(phase), StaleInput(HUG_T + 0.5, "chest"))
    assert arm(cmds) == [MoveArms(HUG_T + 0.5, "release", {"reason": "stale:chest"})]
    assert state.phase is Phase.RELEASING


@pytest.mark.parametrize("phase", sorted(set(Phase) - HOLDING))
def test_stale_input_outside_a_hug_moves_nothing(phase: Phase) -> None:
    state = reach(phase)
    after, cmds = step(state, StaleInput(HUG_T + 0.5, "chest"))
    assert not arm(cmds) and after.phase is phase


def test_paper_settings_have_no_staleness_check() -> None:
    _, cmds = step(hugging(HugRules.paper()), Tick(HUG_T + 100.0))
    assert cmds == ()


def test_nobody_to_hug_after_closing_releases() -> None:
    state = reach(Phase.EMBRACED, HugRules(contact_timeout_s=10.0))
    state, cmds = step(state, Tick(15.9))
    assert cmds == ()
    state, cmds = step(state, Tick(16.0))
    assert arm(cmds) == [MoveArms(16.0, "release", {"reason": "no_contact"})]


def test_service_lost_during_a_hug_releases_then_faults() -> None:
    state, cmds = step(hugging(), ServiceLost(HUG_T + 0.5, "perception"))
    assert arm(cmds) == [MoveArms(HUG_T + 0.5, "release", {"reason": "service_lost:perception"})]
    assert phases(cmds) == [Phase.FAULT]
    state, cmds = feed(state, [GestureDetected(HUG_T + 1.2, "squeeze"), seen(HUG_T + 2.0)])
    assert not arm(cmds, "invite") and not phases(cmds)
    state, cmds = step(state, ServicesReady(HUG_T + 5.0))
    assert cmds == ()  # ready is a flag: FAULT is left on a Tick
    state, cmds = step(state, Tick(HUG_T + 5.05))
    assert arm(cmds) == [MoveArms(HUG_T + 5.05, "rest", {"reason": "fault_cleared"})]
    assert phases(cmds) == [Phase.IDLE]
    state, cmds = feed(state, [seen(HUG_T + 5.5), seen(HUG_T + 6.0)])
    assert cmds == ()  # the user has not left yet
    state, cmds = feed(state, [UserGone(HUG_T + 6.5), seen(HUG_T + 8.0)])
    assert arm(cmds, "invite")


def test_service_lost_while_inviting_opens_the_arms() -> None:
    state, cmds = step(reach(Phase.INVITING), ServiceLost(3.0, "vision"))
    assert arm(cmds) == [MoveArms(3.0, "release", {"reason": "service_lost:vision"})]
    assert state.phase is Phase.FAULT


def test_service_lost_when_idle_still_sends_a_release() -> None:
    state, cmds = step(reach(Phase.IDLE), ServiceLost(3.0, "arms"))
    assert cmds == (
        MoveArms(3.0, "release", {"reason": "service_lost:arms"}),
        StateChanged(3.0, Phase.FAULT, "service_lost:arms"),
    )
    state, cmds = step(state, ServicesReady(4.0))
    assert phases(cmds) == []
    state, cmds = step(state, Tick(4.05))
    assert phases(cmds) == [Phase.IDLE] and arm(cmds, "rest")


def test_arm_fault_releases() -> None:
    state, cmds = step(reach(Phase.SQUEEZING), ArmsReport(HUG_T + 1.0, "fault", {"code": 3}))
    assert released(cmds) and state.phase is Phase.FAULT


def test_arm_refusing_the_embrace_releases() -> None:
    state, cmds = step(reach(Phase.CLOSING), ArmsReport(2.5, "refused", {"command": "embrace"}))
    assert released(cmds) and state.phase is Phase.RELEASING


def test_an_invite_refused_by_the_arms_ends_the_invitation() -> None:
    state, cmds = step(reach(Phase.INVITING), ArmsReport(2.5, "refused", {"command": "invite"}))
    assert arm(cmds) == [MoveArms(2.5, "rest", {"reason": "arm_refused"})]
    assert state.phase is Phase.IDLE
    state, cmds = feed(state, [seen(3.0), seen(4.0)])
    assert cmds == ()  # not invited again while the same person stands there


# ----------------------------------------------------------------------- the latched e-stop


@pytest.mark.parametrize("phase", BEHAVIOR_HOLDS)
def test_the_arms_estop_stops_behavior_in_every_phase_and_nothing_is_echoed(phase: Phase) -> None:
    state = reach(phase)
    t = state.since + 0.1
    state, cmds = feed(
        state,
        [
            ArmsReport(t, "released", {"reason": "estop", "was": "embraced"}),
            ArmsReport(t, "stopped", {"by": "console"}),
        ],
    )
    assert arm(cmds) == [] and state.phase is Phase.STOPPED
    assert phases(cmds) in ([Phase.STOPPED], [])


def test_behavior_never_ends_an_estop_only_the_operators_reset_does() -> None:
    """Whatever happens while stopped (faults and their end, the arms at rest, services lost
    and back, a visitor walking up, gestures, a minute of ticks) behavior sends nothing that
    could move the arms, rest included; the arms' report of an operator's reset ends it."""
    state = reach(Phase.STOPPED)
    t = HUG_T + 0.5
    events: list[Event] = [
        ArmsReport(t, "fault", {"reason": "lost feedback"}),
        ArmsReport(t + 1, "at_rest"),
        ServiceLost(t + 2, "arms"),
        ServicesReady(t + 3),
        UserGone(t + 4),
        seen(t + 5),
        seen(t + 6, approaching=True, distance_m=1.0),
        ContactOn(t + 7, has_baseline=True),
        GestureDetected(t + 8, "squeeze"),
        ContactOff(t + 9),
        ArmsReport(t + 10, "refused", {"reason": "emergency stop: an operator must reset"}),
        ArmsReport(t + 11, "released", {"reason": "command"}),
        *_ticks(t + 12, t + 72, dt=0.5),
    ]
    state, cmds = feed(state, events)
    assert arm(cmds) == [] and phases(cmds) == [] and state.phase is Phase.STOPPED
    state, cmds = step(state, ArmsReport(t + 80, "reset", {"by": "operator", "latched": True}))
    assert phases(cmds) == [Phase.IDLE] and arm(cmds) == []
    state, cmds = feed(state, [UserGone(t + 81), *(seen(t + 82 + 0.1 * i) for i in range(5))])
    assert arm(cmds, "invite"), "after the reset the robot invites again"


def test_a_behavior_started_under_a_latched_estop_stops_on_the_arms_refusal() -> None:
    state, cmds = step(
        reach(Phase.INVITING),
        ArmsReport(
            2.5,
            "refused",
            {"command": "invite", "reason": "emergency stop: an operator must reset the arms"},
        ),
    )
    assert arm(cmds) == [] and state.phase is Phase.STOPPED


# ------------------------------------------------------------------- acknowledged release


def _ticks(t0: float, t1: float, dt: float = 0.05) -> list[Tick]:
    return [Tick(round(t0 + i * dt, 6)) for i in range(round((t1 - t0) / dt) + 1)]


def _releases(cmds: Sequence[Command]) -> list[tuple[float, object]]:
    return [(c.t, c.params.get("retry")) for c in arm(cmds, "release")]


def test_a_release_is_resent_until_the_arms_answer() -> None:
    t = HUG_T + 1.0
    state, cmds = step(hugging(GUARD0), ContactOff(t))
    assert arm(cmds) == [MoveArms(t, "release", {"reason": "contact_off"})]
    state, cmds = feed(state, _ticks(t + 0.05, t + 1.2))
    assert arm(cmds) == [
        MoveArms(t + 0.5, "release", {"reason": "contact_off", "retry": 1}),
        MoveArms(t + 1.0, "release", {"reason": "contact_off", "retry": 2}),
    ]
    assert state.phase is Phase.RELEASING
    state, cmds = step(state, ArmsReport(t + 1.3, "released", {"reason": "command"}))
    assert phases(cmds) == [Phase.IDLE] and not arm(cmds)
    state, cmds = feed(state, _ticks(t + 1.35, t + 10.0, 0.25))
    assert cmds == ()  # answered: no more releases


@pytest.mark.parametrize(
    "answer",
    [
        ArmsReport(0.0, "released", {"reason": "command"}),
        ArmsReport(0.0, "released", {"reason": "torque"}),
        ArmsReport(0.0, "released", {}),
        ArmsReport(0.0, "at_rest"),
    ],
)
def test_any_release_or_at_rest_acknowledges(answer: ArmsReport) -> None:
    state, _ = feed(hugging(GUARD0), [ContactOff(HUG_T + 1.0), Tick(HUG_T + 1.6)])
    state, _ = step(state, replace(answer, t=HUG_T + 2.0))
    assert state.phase is Phase.IDLE and state.release_sent is None
    _, cmds = feed(state, _ticks(HUG_T + 2.05, HUG_T + 8.0, 0.25))
    assert not released(cmds)


def test_retries_run_on_message_time_not_on_event_count() -> None:
    state, _ = step(hugging(GUARD0), ContactOff(HUG_T + 1.0))
    state, cmds = feed(state, _ticks(HUG_T + 1.0, HUG_T + 1.45, 0.001))
    assert not released(cmds)  # 450 Ticks within the retry period: none re-sent
    state, cmds = step(state, GestureDetected(HUG_T + 1.6, "pat"))
    assert not released(cmds)  # only Ticks re-send
    _, cmds = step(state, Tick(HUG_T + 1.6))
    assert _releases(cmds) == [(HUG_T + 1.6, 1)]


def test_a_release_nobody_answers_faults_loudly_and_keeps_releasing() -> None:
    t = HUG_T + 1.0
    state, _ = step(hugging(GUARD0), ContactOff(t))
    state, cmds = feed(state, _ticks(t + 0.05, t + 2.95))
    assert [r for _, r in _releases(cmds)] == [1, 2, 3, 4, 5]
    assert state.phase is Phase.RELEASING
    state, cmds = step(state, Tick(t + 3.0))
    assert cmds == (
        MoveArms(t + 3.0, "release", {"reason": "release_unacknowledged"}),
        StateChanged(t + 3.0, Phase.FAULT, "release_unacknowledged"),
    )
    assert not state.arms_ok  # the ready services alone do not end this fault
    state, cmds = feed(state, _ticks(t + 3.05, t + 6.0))
    assert _releases(cmds) == [(t + 4.0, 1), (t + 5.0, 2), (t + 6.0, 3)]  # every fault_retry_s
    assert state.phase is Phase.FAULT
    state, cmds = step(state, ArmsReport(t + 6.2, "released", {"reason": "command"}))
    assert cmds == () and state.phase is Phase.FAULT  # opening is not yet at rest
    state, cmds = step(state, ArmsReport(t + 7.0, "at_rest"))
    assert cmds == () and state.arms_ok and state.release_sent is None
    state, cmds = step(state, Tick(t + 7.05))
    assert arm(cmds) == [MoveArms(t + 7.05, "rest", {"reason": "fault_cleared"})]
    assert phases(cmds) == [Phase.IDLE]


def test_release_timings_are_settings() -> None:
    config = HugRules(regrip_guard_s=0.0, release_retry_s=0.2, release_ack_timeout_s=1.0)
    state, _ = step(hugging(config), ContactOff(HUG_T + 1.0))
    state, cmds = feed(state, _ticks(HUG_T + 1.05, HUG_T + 1.95))
    assert [r for _, r in _releases(cmds)] == [1, 2, 3, 4]
    state, cmds = step(state, Tick(HUG_T + 2.0))
    assert phases(cmds) == [Phase.FAULT]


# -------------------------------------------------------------------- the way out of FAULT


def test_an_arm_fault_with_every_service_alive_is_not_permanent() -> None:
    """The reproduced trap: ServicesReady, then an arm fault; readiness never changes again."""
    state, cmds = feed(reach(Phase.IDLE), [ArmsReport(1.0, "fault", {"reason": "left feedback"})])
    assert arm(cmds) == [MoveArms(1.0, "release", {"reason": "arm_fault"})]
    state, cmds = feed(state, _ticks(1.05, 4.0))
    assert _releases(cmds) == [(2.0, 1), (3.0, 2), (4.0, 3)]  # arms still faulted: no way out
    assert state.phase is Phase.FAULT
    state, cmds = feed(state, [ArmsReport(4.2, "released", {"reason": "command"})])
    state, cmds = feed(state, [ArmsReport(4.6, "at_rest"), *_ticks(4.6, 5.0)])
    assert arm(cmds) == [MoveArms(4.6, "rest", {"reason": "fault_cleared"})]
    assert phases(cmds) == [Phase.IDLE]


def test_fault_lasts_at_least_fault_hold_s() -> None:
    state, _ = step(reach(Phase.HUGGING), ServiceLost(HUG_T + 0.5, "vision"))
    state, cmds = feed(state, [ServicesReady(HUG_T + 0.6), *_ticks(HUG_T + 0.6, HUG_T + 1.45)])
    assert state.phase is Phase.FAULT and not arm(cmds, "rest")
    state, cmds = step(state, Tick(HUG_T + 1.5))
    assert phases(cmds) == [Phase.IDLE]
    config = HugRules(fault_hold_s=5.0)
    state, _ = step(reach(Phase.HUGGING, config), ServiceLost(HUG_T + 0.5, "vision"))
    state, cmds = feed(state, [ServicesReady(HUG_T + 0.6), *_ticks(HUG_T + 0.6, HUG_T + 5.45)])
    assert state.phase is Phase.FAULT
    _, cmds = step(state, Tick(HUG_T + 5.5))
    assert phases(cmds) == [Phase.IDLE]


def test_fault_waits_for_every_needed_service() -> None:
    state, _ = step(reach(Phase.HUGGING), ServiceLost(HUG_T + 0.5, "vision"))
    state, cmds = feed(state, _ticks(HUG_T + 0.55, HUG_T + 30.0, 0.5))
    assert state.phase is Phase.FAULT and not arm(cmds, "rest")
    _, cmds = feed(state, [ServicesReady(HUG_T + 31.0), Tick(HUG_T + 31.0)])
    assert phases(cmds) == [Phase.IDLE]


def test_fault_stops_resending_once_the_arms_are_at_rest() -> None:
    state, _ = step(reach(Phase.HUGGING), ServiceLost(HUG_T + 0.5, "vision"))
    state, cmds = feed(
        state, [*_ticks(HUG_T + 0.55, HUG_T + 1.5), ArmsReport(HUG_T + 2.0, "at_rest")]
    )
    assert _releases(cmds) == [(HUG_T + 1.5, 1)]
    _, cmds = feed(state, _ticks(HUG_T + 2.05, HUG_T + 20.0, 0.5))
    assert not released(cmds)


@pytest.mark.parametrize(
    "phase",
    [Phase.IDLE, Phase.INVITING, Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING, Phase.RELEASING],
)
def test_entering_fault_always_sends_release(phase: Phase) -> None:
    state, cmds = step(reach(phase), ArmsReport(HUG_T + 0.5, "fault"))
    assert arm(cmds) == [MoveArms(HUG_T + 0.5, "release", {"reason": "arm_fault"})]
    assert state.phase is Phase.FAULT and state.await_user_leave


def test_an_arm_fault_while_in_fault_releases_again_until_at_rest() -> None:
    state, _ = step(reach(Phase.HUGGING), ServiceLost(HUG_T + 0.5, "vision"))
    state, _ = feed(state, [ArmsReport(HUG_T + 1.0, "at_rest"), ServicesReady(HUG_T + 1.1)])
    state, cmds = step(state, ArmsReport(HUG_T + 1.2, "fault"))
    assert arm(cmds) == [MoveArms(HUG_T + 1.2, "release", {"reason": "arm_fault"})]
    state, cmds = feed(state, _ticks(HUG_T + 1.25, HUG_T + 2.2))
    assert state.phase is Phase.FAULT and _releases(cmds) == [(HUG_T + 2.2, 1)]
    _, cmds = feed(state, [ArmsReport(HUG_T + 2.5, "at_rest"), Tick(HUG_T + 2.5)])
    assert phases(cmds) == [Phase.IDLE]


def test_a_restarted_arms_service_forgets_the_old_fault() -> None:
    """A new arms process at rest answers release without at_rest: it must not hold FAULT."""
    state, _ = step(reach(Phase.HUGGING), ArmsReport(HUG_T + 0.5, "fault"))
    state, _ = feed(state, [ServiceLost(HUG_T + 1.0, "arms"), ServicesReady(HUG_T + 4.0)])
    _, cmds = feed(state, [ArmsReport(HUG_T + 4.1, "released", {"reason": "command"})])
    _, cmds = step(_, Tick(HUG_T + 4.2))
    assert phases(cmds) == [Phase.IDLE] and arm(cmds, "rest")


def test_a_fault_never_invites_the_person_still_close() -> None:
    state, _ = step(reach(Phase.IDLE), seen(1.0, in_personal_space=False))
    state, _ = step(state, ArmsReport(1.5, "fault"))
    state, _ = feed(state, [seen(2.0), ArmsReport(2.5, "at_rest"), Tick(2.6)])
    assert state.phase is Phase.IDLE
    state, cmds = feed(state, [seen(3.0), seen(4.0)])
    assert cmds == ()
    state, cmds = feed(state, [seen(5.0, in_personal_space=False), seen(6.0)])
    assert arm(cmds, "invite")


# -------------------------------------------------- every holding phase has a timeout


def test_closing_that_never_finishes_releases() -> None:
    state = reach(Phase.CLOSING)  # closing since t = 2.0
    state, cmds = feed(state, [*_ticks(2.05, 21.55, 0.5), Tick(21.95)])
    assert cmds == ()
    state, cmds = step(state, Tick(22.0))
    assert arm(cmds) == [MoveArms(22.0, "release", {"reason": "closing_timeout"})]
    assert phases(cmds) == [Phase.RELEASING]
    state = reach(Phase.CLOSING, HugRules(closing_timeout_s=8.0))
    _, cmds = step(state, Tick(10.0))
    assert arm(cmds, "release")


HOLDING_PHASES = [Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING, Phase.ROBOT_GESTURE]


@pytest.mark.parametrize("service", ["sensor", "perception", "arms"])
@pytest.mark.parametrize("phase", [*HOLDING_PHASES, Phase.SQUEEZING])
def test_a_silent_status_releases_in_every_holding_phase(phase: Phase, service: str) -> None:
    """Ticks alone (message time running on through silence) find the silent service."""
    state = reach(phase, NO_STALE)
    t = HUG_T + 0.3
    state, cmds = feed(state, [StatusSeen(t, service), StatusSeen(t, "vision")])
    state, cmds = feed(state, _ticks(t, t + 2.5))
    assert not released(cmds) and state.phase in HOLDING
    state, cmds = step(state, Tick(t + 2.55))
    assert arm(cmds) == [MoveArms(t + 2.55, "release", {"reason": f"stale:{service}"})]
    assert phases(cmds)[-1] is Phase.RELEASING


def test_statuses_that_keep_coming_keep_the_hug() -> None:
    state = reach(Phase.EMBRACED, NO_STALE)
    events: list[Event] = []
    for i in range(9):  # 9 s of statuses at 1 Hz, Ticks in between
        events += [StatusSeen(6.1 + i, s) for s in ("sensor", "perception", "arms")]
        events += _ticks(6.1 + i, 7.0 + i, 0.1)
    state, cmds = feed(state, events)
    assert cmds == () and state.phase is Phase.EMBRACED


def test_status_staleness_needs_a_first_status_and_watches_only_hold_needs() -> None:
    state = reach(Phase.EMBRACED, NO_STALE)
    _, cmds = feed(state, [StatusSeen(6.1, "vision"), Tick(15.0)])
    assert cmds == ()  # vision is not in hold_needs; the others were never seen
    config = HugRules(stale_after_s=0.0, hold_needs=("vision",), status_stale_s=1.0)
    state = reach(Phase.EMBRACED, config)
    _, cmds = feed(state, [StatusSeen(6.1, "sensor"), StatusSeen(6.1, "vision"), Tick(7.2)])
    assert arm(cmds) == [MoveArms(7.2, "release", {"reason": "stale:vision"})]


def test_no_invitation_while_a_status_is_silent() -> None:
    state, _ = feed(reach(Phase.IDLE), [StatusSeen(1.0, "sensor"), Tick(4.0)])
    assert silent_services(state, 4.0) == ("sensor",)
    state, cmds = step(state, seen(4.0))
    assert cmds == ()
    state, cmds = feed(state, [StatusSeen(5.0, "sensor"), seen(5.1)])
    assert arm(cmds, "invite")  # back: the same user may be invited now


def test_a_silent_status_ends_an_invitation() -> None:
    state, _ = feed(initial_state(PAPER), [StatusSeen(0.9, "perception"), *INVITE])
    assert state.phase is Phase.INVITING
    state, cmds = step(state, Tick(3.5))
    assert arm(cmds) == [MoveArms(3.5, "rest", {"reason": "stale:perception"})]


def test_the_new_safety_rules_stay_on_in_paper_mode() -> None:
    paper, default = HugRules.paper(), HugRules()
    for name in (
        "closing_timeout_s",
        "release_retry_s",
        "release_ack_timeout_s",
        "fault_retry_s",
        "fault_hold_s",
        "status_stale_s",
        "hold_needs",
    ):
        assert getattr(paper, name) == getattr(default, name), name
    state, _ = step(reach(Phase.HUGGING, paper), StatusSeen(HUG_T + 0.2, "sensor"))
    _, cmds = step(state, Tick(HUG_T + 3.0))
    assert arm(cmds) == [MoveArms(HUG_T + 3.0, "release", {"reason": "stale:sensor"})]
    state = reach(Phase.CLOSING, paper)
    _, cmds = step(state, Tick(22.0))
    assert arm(cmds) == [MoveArms(22.0, "release", {"reason": "closing_timeout"})]


# ------------------------------------------------------------------- a (re)started behavior


def test_a_fresh_behavior_invites_nobody_until_its_space_was_seen_empty() -> None:
    """A restarted behavior must not invite the person it just released, arms still opening."""
    state = initial_state(PAPER)
    assert state.await_user_leave
    state, cmds = feed(state, [ServicesReady(0.0), *(seen(0.1 * i) for i in range(1, 30))])
    assert cmds == () and state.phase is Phase.IDLE
    state, cmds = feed(state, [seen(3.0, in_personal_space=False), seen(3.5)])
    assert arm(cmds) == [MoveArms(3.5, "invite")]


# ---------------------------------------------------------------------------- determinism


def _hug_with_gestures(seed: int) -> tuple[Command, ...]:
    events: list[Event] = []
    t = HUG_T + 0.2
    for label in ("rub", "pat", "squeeze", "hold", "rub", "pat", "squeeze", "rub"):
        events += detections(label, t, t + 2.8)
        t += 3.0
    _, cmds = feed(hugging(seed=seed), events)
    return cmds


def test_the_same_seed_gives_the_same_hug() -> None:
    assert _hug_with_gestures(42) == _hug_with_gestures(42)
    runs = {tuple(d.chosen for d in decisions(_hug_with_gestures(s))) for s in range(10)}
    assert len(runs) > 1


def test_every_decision_replays_from_its_record() -> None:
    for d in decisions(_hug_with_gestures(3)):
        assert eq3.choose(d.probabilities, d.draw) == d.chosen


def test_behavior_holder_matches_step() -> None:
    behavior = Behavior(PAPER, seed=5)
    events: list[Event] = [*SCRIPT[Phase.HUGGING], *detections("rub", HUG_T + 0.2, HUG_T + 4.0)]
    out = tuple(c for e in events for c in behavior.handle(e))
    state, cmds = feed(initial_state(PAPER, seed=5), events)
    assert out == cmds and behavior.state == state


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError, match="regrip_guard_s"):
        HugRules(regrip_guard_s=-0.1)
    with pytest.raises(ValueError, match="invite_timeout_s"):
        HugRules(invite_timeout_s=math.inf)
    with pytest.raises(ValueError, match="height_samples"):
        HugRules(height_samples=0)
    with pytest.raises(ValueError, match="cannot be turned off"):
        HugRules(closing_timeout_s=0.0)
    with pytest.raises(ValueError, match="release_retry_s"):
        HugRules(release_retry_s=math.nan)
    with pytest.raises(ValueError, match="fault_hold_s"):
        HugRules(fault_hold_s=-1.0)


def test_unknown_gesture_labels_are_refused() -> None:
    with pytest.raises(ValueError, match="not one of"):
        GestureDetected(1.0, "tickle")  # type: ignore[arg-type]


# ------------------------------------------------------------------ no state traps a person


START = st.sampled_from(
    [Phase.IDLE, Phase.INVITING, Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING, Phase.SQUEEZING]
)
SETTINGS = st.sampled_from([HugRules(), GUARD0, HugRules.paper()])


def _assert_release_is_at_hand(state: HugMemory, t: float) -> None:
    """A release event from this state yields a release command in the same step."""
    after_torque, cmds = step(state, ArmsReport(t, "released", {"reason": "torque"}))
    assert released(cmds)
    assert after_torque.phase in (Phase.IDLE, Phase.FAULT)
    guard = state.settings.regrip_guard_s
    after_off, at_once = step(state, ContactOff(t))
    _, after_guard = step(after_off, Tick(t + guard))
    # At once, or held through a possible re-grip by the guard, and no longer than that.
    assert released(at_once) or (guard > 0 and after_off.phase in HOLDING and released(after_guard))
    guard_free = replace(state, settings=replace(state.settings, regrip_guard_s=0.0))
    _, cmds = step(guard_free, ContactOff(t))
    assert released(cmds)


def _assert_no_dead_end(state: HugMemory, t: float) -> None:
    """RELEASING re-sends and faults without an answer; FAULT has a way out once the cause
    is gone (services ready, arms at rest, the hold time over), and leaves with a rest."""
    s = state.settings
    if state.phase is Phase.RELEASING:
        end = state.since + s.release_ack_timeout_s
        after, cmds = feed(state, [Tick(max(t, end - 0.01)), Tick(max(t, end))])
        assert released(cmds) and after.phase is Phase.FAULT
    if state.phase is Phase.FAULT:
        if state.release_sent is not None:
            after, cmds = step(state, Tick(max(t, state.release_sent + s.fault_retry_s)))
            assert released(cmds) or (after.phase is Phase.IDLE and arm(cmds, "rest"))
        late = max(t, state.since + s.fault_hold_s)
        events: list[Event] = [ServicesReady(t), ArmsReport(t, "at_rest"), Tick(late)]
        after, cmds = feed(state, events)
        assert after.phase is Phase.IDLE and arm(cmds, "rest")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(START, SETTINGS, st.integers(0, 2**32), st.data())
def test_no_reachable_state_can_trap_a_person(
    start: Phase, config: HugRules, seed: int, data: st.DataObject
) -> None:
    model = SQUEEZER if start is Phase.SQUEEZING else PAPER
    state = reach(start, config, model, seed)
    _assert_release_is_at_hand(state, HUG_T + 0.1)
    for event in data.draw(hug_events(HUG_T + 0.1)):
        state, cmds = step(state, event)
        changes = phases(cmds)
        assert not changes or changes[-1] is state.phase  # the last change is the phase
        if state.phase is Phase.STOPPED:  # the arms' latched e-stop holds them open
            # a timer expiring in the same step may still release: never anything else
            assert all(c.kind == "release" for c in arm(cmds)), cmds
            continue
        assert not released(cmds) or state.phase in (Phase.RELEASING, Phase.IDLE, Phase.FAULT)
        _assert_release_is_at_hand(state, event.t + 0.05)
        _assert_no_dead_end(state, event.t + 0.05)


@pytest.mark.parametrize("phase", [Phase.CLOSING, Phase.EMBRACED, Phase.HUGGING])
def test_a_silent_perception_heartbeat_releases_within_half_a_second(phase: Phase) -> None:
    """A frozen perception (or a silent chest) is seen before the slow status says so, and
    before the baseline too: perception's heartbeat stops at once."""
    state = reach(phase, NO_STALE)
    t = HUG_T + 0.3
    state, cmds = feed(state, [HeartbeatSeen(t, "perception"), *_ticks(t, t + 0.5)])
    assert not released(cmds)
    state, cmds = step(state, Tick(t + 0.55))
    assert arm(cmds) == [MoveArms(t + 0.55, "release", {"reason": "stale:perception"})]
