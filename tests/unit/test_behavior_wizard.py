"""Wizard-of-Oz mode: the operator chooses the responses, the safety rules stay."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.behavior import eq3
from services.behavior.core import (
    WIZARD_ACTIONS,
    Answer,
    ArmsReport,
    Command,
    ContactOff,
    Decision,
    HugMemory,
    HugRules,
    MoveArms,
    Phase,
    ServiceLost,
    Tick,
    WizardAction,
    WizardTrigger,
    initial_state,
    step,
)
from services.behavior.wizard import HELP, Keymap, keys_of
from tests.helpers.behavior_events import operator_events
from tests.helpers.behavior_script import (
    HUG_T,
    PAPER,
    SCRIPT,
    arm,
    decisions,
    detections,
    feed,
    phases,
    reach,
    released,
)

pytestmark = pytest.mark.unit

WIZ = HugRules(wizard=True, stale_after_s=0.0)  # these hugs send no perception stream


def wizard_hug(config: HugRules = WIZ) -> HugMemory:
    state, _ = feed(initial_state(PAPER, config, seed=1), SCRIPT[Phase.HUGGING])
    assert state.phase is Phase.HUGGING
    return state


def ask(state: HugMemory, t: float, action: WizardAction) -> tuple[HugMemory, tuple[Command, ...]]:
    return step(state, WizardTrigger(t, action, "ana"))


def answers(cmds: Sequence[Command]) -> list[Answer]:
    return [c for c in cmds if isinstance(c, Answer)]


def refusals(cmds: Sequence[Command]) -> list[Answer]:
    return [c for c in answers(cmds) if not c.accepted]


# -------------------------------------------------------------------------- no automatic answers


@pytest.mark.parametrize("label", eq3.GESTURES)
def test_detections_are_never_answered_in_wizard_mode(label: eq3.Gesture) -> None:
    _, cmds = feed(wizard_hug(), detections(label, HUG_T + 0.2, HUG_T + 6.0))
    assert not decisions(cmds) and not arm(cmds)  # no draws, no proactive gestures


def test_the_last_detected_action_is_the_decisions_trigger() -> None:
    state, _ = feed(wizard_hug(), detections("pat", HUG_T + 0.2, HUG_T + 1.0))
    state, cmds = ask(state, HUG_T + 1.1, "rub")
    [d] = decisions(cmds)
    assert (d.trigger_action, d.chosen, d.mode) == ("pat", "rub", "wizard")


# ------------------------------------------------------------------------------- the requests


@pytest.mark.parametrize("action", ["rub", "pat", "squeeze"])
def test_a_gesture_request_is_a_fixed_gesture_with_a_replayable_record(
    action: WizardAction,
) -> None:
    state, cmds = ask(wizard_hug(), HUG_T + 0.5, action)
    assert arm(cmds) == [MoveArms(HUG_T + 0.5, "gesture", {"gesture": action})]
    [d] = decisions(cmds)
    assert d.probabilities == {g: float(g == action) for g in eq3.GESTURES}
    assert d.draw == 0.0 and d.excluded == ()
    assert eq3.choose(d.probabilities, d.draw) == d.chosen == action
    assert state.phase is Phase.ROBOT_GESTURE
    state, cmds = step(state, Tick(HUG_T + 0.5 + WIZ.ignore_s))
    assert state.phase is Phase.HUGGING


def test_decisions_are_numbered() -> None:
    state, a = ask(wizard_hug(), HUG_T + 0.5, "rub")
    state, b = ask(state, HUG_T + 3.5, "pat")
    assert [d.index for d in decisions(a + b)] == [0, 1]


def test_a_request_while_a_gesture_runs_is_refused() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "rub")
    state, cmds = ask(state, HUG_T + 1.0, "pat")
    [r] = refusals(cmds)
    assert "gesture is running" in r.reason and not arm(cmds)


def test_held_squeeze_starts_and_stops_on_request() -> None:
    state, cmds = ask(wizard_hug(), HUG_T + 0.5, "squeeze_start")
    assert [c.kind for c in arm(cmds)] == ["squeeze_start"]
    assert decisions(cmds)[0].chosen == "squeeze"
    assert state.phase is Phase.SQUEEZING
    state, cmds = feed(state, detections("hold", HUG_T + 0.6, HUG_T + 4.0))
    assert state.phase is Phase.SQUEEZING and not arm(cmds)  # the operator decides, not hold
    state, cmds2 = ask(state, HUG_T + 4.1, "squeeze_start")
    assert refusals(cmds2)
    state, cmds2 = ask(state, HUG_T + 4.2, "squeeze_stop")
    assert [c.kind for c in arm(cmds2)] == ["squeeze_stop"]
    assert state.phase is Phase.HUGGING
    _, cmds2 = ask(state, HUG_T + 4.3, "squeeze_stop")
    assert refusals(cmds2)[0].reason == "not squeezing"


def test_rub_during_a_held_squeeze_is_layered_on_it() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "squeeze_start")
    state, cmds = ask(state, HUG_T + 1.0, "rub")
    assert arm(cmds) == [MoveArms(HUG_T + 1.0, "gesture", {"gesture": "rub"})]
    assert state.phase is Phase.SQUEEZING
    state, cmds = ask(state, HUG_T + 1.2, "squeeze_stop")  # stopping is always allowed
    assert [c.kind for c in arm(cmds)] == ["squeeze_stop"]


def test_a_fixed_squeeze_while_squeezing_is_refused() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "squeeze_start")
    _, cmds = ask(state, HUG_T + 1.0, "squeeze")
    assert refusals(cmds)[0].reason == "already squeezing"


@pytest.mark.parametrize("phase", [Phase.IDLE, Phase.INVITING, Phase.CLOSING, Phase.EMBRACED])
@pytest.mark.parametrize("action", ["rub", "pat", "squeeze", "squeeze_start"])
def test_requests_outside_a_hug_are_refused(phase: Phase, action: WizardAction) -> None:
    state, _ = feed(initial_state(PAPER, WIZ), SCRIPT[phase])
    after, cmds = ask(state, 9.0, action)
    [r] = refusals(cmds)
    assert "not in a hug" in r.reason and after == state


def test_requests_in_autonomous_mode_are_refused() -> None:
    state, _ = feed(initial_state(PAPER), SCRIPT[Phase.HUGGING])
    after, cmds = ask(state, HUG_T + 0.5, "rub")
    assert refusals(cmds)[0].reason == "wizard mode is off" and after == state


def test_a_request_while_the_hands_are_off_is_refused() -> None:
    state, _ = step(wizard_hug(), ContactOff(HUG_T + 0.5))
    _, cmds = ask(state, HUG_T + 0.6, "rub")
    assert "hands are off" in refusals(cmds)[0].reason


def test_a_squeeze_can_be_stopped_while_the_hands_are_off() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "squeeze_start")
    state, _ = step(state, ContactOff(HUG_T + 0.6))
    state, cmds = ask(state, HUG_T + 0.7, "squeeze_stop")
    assert [c.kind for c in arm(cmds)] == ["squeeze_stop"]
    _, cmds = step(state, Tick(HUG_T + 0.6 + WIZ.regrip_guard_s))
    assert released(cmds)  # and the guard still ends the hug


# ------------------------------------------------------------------------------------- safety


@pytest.mark.parametrize("action", ["rub", "squeeze_start"])
def test_release_ends_a_wizard_gesture_at_once(action: WizardAction) -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, action)
    state, cmds = ask(state, HUG_T + 0.7, "release")
    assert arm(cmds) == [MoveArms(HUG_T + 0.7, "release", {"reason": "wizard"})]
    assert state.phase is Phase.RELEASING


def test_an_operators_release_is_resent_until_the_arms_answer() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "release")
    state, cmds = feed(state, [Tick(HUG_T + 0.8), Tick(HUG_T + 1.0)])
    assert arm(cmds) == [MoveArms(HUG_T + 1.0, "release", {"reason": "wizard", "retry": 1})]
    state, cmds = ask(state, HUG_T + 1.2, "release")  # asked again: sent again at once
    assert arm(cmds) == [MoveArms(HUG_T + 1.2, "release", {"reason": "wizard"})]
    state, _ = step(state, ArmsReport(HUG_T + 1.4, "released", {"reason": "command"}))
    assert state.phase is Phase.IDLE


def test_release_request_lowers_an_invitation_and_is_still_carried_out_when_idle() -> None:
    state, _ = feed(initial_state(PAPER, WIZ), SCRIPT[Phase.INVITING])
    state, cmds = ask(state, 3.0, "release")
    assert [c.kind for c in arm(cmds)] == ["rest"] and state.phase is Phase.IDLE
    _, cmds = ask(state, 3.5, "release")
    [a] = answers(cmds)
    assert a.accepted and "nothing was held" in a.reason
    assert [c.kind for c in arm(cmds)] == ["release"]  # the arms are told to open anyway


@pytest.mark.parametrize("wizard", [True, False])
@pytest.mark.parametrize("phase", list(Phase))
def test_an_operators_release_is_accepted_in_every_phase_and_mode(
    phase: Phase, wizard: bool
) -> None:
    operator_made = {Phase.ROBOT_GESTURE: "rub", Phase.SQUEEZING: "squeeze_start"}
    if wizard and phase in operator_made:  # no automatic answers: the operator starts them
        state, _ = ask(wizard_hug(), HUG_T + 0.2, operator_made[phase])
    else:
        state = reach(phase, replace(WIZ, wizard=wizard))
    assert state.phase is phase
    after, cmds = ask(state, state.since + 0.5, "release")
    [a] = answers(cmds)
    assert a.accepted and a.action == "release"
    assert [c.kind for c in arm(cmds)] in (["release"], ["rest"])
    assert after.phase in (Phase.RELEASING, Phase.IDLE, Phase.FAULT, Phase.STOPPED)
    if phase is Phase.STOPPED:
        assert after.phase is Phase.STOPPED and "operator resets" in a.reason


@pytest.mark.parametrize("action", WIZARD_ACTIONS)
@pytest.mark.parametrize("phase", [Phase.IDLE, Phase.HUGGING, Phase.SQUEEZING])
def test_every_request_gets_exactly_one_answer(phase: Phase, action: WizardAction) -> None:
    state = wizard_hug()
    if phase is Phase.IDLE:
        state, _ = feed(initial_state(PAPER, WIZ), SCRIPT[Phase.IDLE])
    elif phase is Phase.SQUEEZING:
        state, _ = ask(state, HUG_T + 0.5, "squeeze_start")
    _, cmds = ask(state, state.since + 1.0, action)
    [a] = answers(cmds)
    assert a.action == action
    assert a.accepted == bool(arm(cmds))  # carried out exactly when something is sent


@pytest.mark.parametrize("action", ["rub", "squeeze_start"])
def test_torque_and_contact_off_still_release_during_wizard_gestures(
    action: WizardAction,
) -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, action)
    after, cmds = step(state, ArmsReport(HUG_T + 0.6, "released", {"reason": "torque"}))
    assert released(cmds) and after.phase is Phase.IDLE
    after, _ = step(state, ContactOff(HUG_T + 0.6))
    _, cmds = step(after, Tick(HUG_T + 0.6 + WIZ.regrip_guard_s))
    assert released(cmds)


def test_stale_perception_releases_a_wizard_squeeze() -> None:
    state, _ = ask(wizard_hug(HugRules(wizard=True)), HUG_T + 0.5, "squeeze_start")
    state, cmds = step(state, Tick(HUG_T + 0.9))
    assert state.phase is Phase.SQUEEZING
    _, cmds = step(state, Tick(HUG_T + 1.1))
    assert arm(cmds) == [MoveArms(HUG_T + 1.1, "release", {"reason": "stale:perception"})]


def test_service_lost_during_a_wizard_squeeze_faults() -> None:
    state, _ = ask(wizard_hug(), HUG_T + 0.5, "squeeze_start")
    state, cmds = step(state, ServiceLost(HUG_T + 0.6, "arms"))
    assert released(cmds) and phases(cmds)[-1] is Phase.FAULT


CONFIGS = [WIZ, HugRules(wizard=True), replace(HugRules.paper(), wizard=True)]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(CONFIGS), st.data())
def test_no_operator_sequence_can_trap_a_person(config: HugRules, data: st.DataObject) -> None:
    state = wizard_hug(config)
    for event in data.draw(operator_events(HUG_T + 0.1)):
        state, cmds = step(state, event)
        assert all(c.mode == "wizard" for c in cmds if isinstance(c, Decision))
        probe, out = step(state, ArmsReport(event.t + 0.01, "released", {"reason": "torque"}))
        assert released(out) and probe.phase in (Phase.IDLE, Phase.FAULT)


# ------------------------------------------------------------------------------ the console


def test_keys_map_to_requests() -> None:
    km = Keymap()
    assert [km.action(k) for k in "rpsx"] == ["rub", "pat", "squeeze", "release"]
    assert km.action("q") == "quit" and km.action("?") == "help" and km.action("z") is None


def test_big_s_toggles_the_held_squeeze() -> None:
    km = Keymap()
    assert [km.action("S"), km.action("S"), km.action("S")] == [
        "squeeze_start",
        "squeeze_stop",
        "squeeze_start",
    ]


def test_big_s_follows_the_behaviors_state_once_seen() -> None:
    km = Keymap(phase="hugging", toggled=True)
    assert km.action("S") == "squeeze_start"
    km.phase = "squeezing"
    assert km.action("S") == "squeeze_stop"
    assert km.action("S") == "squeeze_stop"  # still squeezing: the stop was not seen yet


def test_typed_lines_take_words_or_keys() -> None:
    assert keys_of("rub squeeze_start\n") == ["rub", "squeeze_start"]
    assert keys_of("rp x\n") == ["r", "p", "x"]
    assert keys_of("   \n") == []
    assert "S squeeze start/stop" in HELP
