"""Switching off any one safety rule makes a test fail.

Each rule below is disabled the way a careless change would disable it (a check that returns
"fine", a timer that never fires, a refusal put back); the tests named beside it are then run
under that change and must fail. A safety rule that can be switched off without a test
failing is untested. The same tests pass unchanged in the rest of the suite.

One file, so the list of rules is read in one place; it grows by a few lines per rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from common import access, runtime
from services.arms import (
    admission,
    commands,
    contact,
    core,
    phases,
    plausibility,
    release,
    supervision,
)
from services.behavior import core as behavior
from services.behavior import release as behavior_release
from services.behavior import timers as behavior_timers
from services.behavior import transitions as behavior_transitions
from services.behavior import wizard_rules
from sim.arms import failsafe
from tests.unit import (
    test_access,
    test_arms_admission,
    test_arms_core,
    test_arms_failsafe,
    test_arms_plausibility,
    test_arms_release,
    test_behavior_core,
    test_behavior_wizard,
    test_runtime_hardening,
)
from tests.unit.test_runtime_hardening import fake  # noqa: F401 (the fixture, for the runtime rules)

pytestmark = pytest.mark.unit


@dataclass(frozen=True)
class Rule:
    name: str
    target: Any
    attr: str
    off: Callable[[Callable[..., Any]], Callable[..., Any]]
    """Given the real function, the function that breaks the rule."""
    tests: tuple[Callable[[], None], ...]


def _never(_real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda *_a, **_k: None


def _false(_real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda *_a, **_k: False


def _no_timer(_real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda state, _t: (state, [])


def _silent_as_idle(real: Callable[..., Any]) -> Callable[..., Any]:
    def idle(self: core.ArmController) -> core.Output:
        return replace(real(self), send=True)

    return idle


def _every_tick_is_a_reading(real: Callable[..., Any]) -> Callable[..., Any]:
    def update(self: contact.ContactStop, torques: Any, new: Any = (True, True)) -> Any:
        return real(self, torques, (True, True))

    return update


def _raise_without_gap(_real: Callable[..., Any]) -> Callable[..., Any]:
    def grant(self: release.ReleaseThreshold, now: float, want_s: float, track: Any) -> None:
        self._windows.append(release.Window.of(now, now + want_s, track, self.raise_of(track.name)))

    return grant


def _flat_raise(_real: Callable[..., Any]) -> Callable[..., Any]:
    def raised_by(self: release.Window, now: float) -> float:
        """The paper's flat 40 Nm for the whole motion."""
        settings = release.ArmsSettings()
        full = settings.release_gesture_nm - settings.release_nm
        return full if self.start_s <= now < self.end_s else 0.0

    return raised_by


def _squeeze_keeps_40(_real: Callable[..., Any]) -> Callable[..., Any]:
    def limit(self: release.ReleaseThreshold, squeeze: Any) -> Any:
        return np.full(squeeze.shape, self.s.release_gesture_nm)

    return limit


def _refuse_release_when_stopped(real: Callable[..., Any]) -> Callable[..., Any]:
    def refusal(self: core.ArmController, cmd: core.Command) -> str | None:
        if cmd.kind == "release" and self.phase in ("stopped", "fault"):
            return "emergency stop: send rest to re-arm"
        result: str | None = real(self, cmd)
        return result

    return refusal


def _stand_still(_real: Callable[..., Any]) -> Callable[..., Any]:
    def stop(c: core.ArmController, _now: float) -> None:
        c.clear_motion()
        c.enter(phases.STOPPED)

    return stop


def _latch_ignored(real: Callable[..., Any]) -> Callable[..., Any]:
    def refusal(c: core.ArmController, cmd: core.Command) -> str | None:
        latched, c.estop_latched = c.estop_latched, False
        try:
            result: str | None = real(c, cmd)
        finally:
            c.estop_latched = latched
        return result

    return refusal


def _recover_unlatched(real: Callable[..., Any]) -> Callable[..., Any]:
    def recover(c: core.ArmController) -> None:
        latched, c.estop_latched = c.estop_latched, False
        real(c)
        c.estop_latched = latched

    return recover


def _as_usual(_real: Callable[..., Any]) -> Callable[..., Any]:
    """STOPPED handled as any other phase."""
    dispatch: Callable[..., Any] = behavior_transitions._dispatch
    return dispatch


def _invite_while_releasing(real: Callable[..., Any]) -> Callable[..., Any]:
    def refusal(self: core.ArmController, cmd: core.Command) -> str | None:
        if cmd.kind == "invite" and self.phase == "releasing":
            return None
        result: str | None = real(self, cmd)
        return result

    return refusal


def _stay_where_found(_real: Callable[..., Any]) -> Callable[..., Any]:
    def recover(c: core.ArmController) -> None:
        c.fault_reason = ""
        c.motion.ref = supervision.JerkLimitedReference(c.measured(), c.s.accel_dps2, c.s.jerk_dps3)
        c.enter(phases.REST)

    return recover


def _not_while_closing(real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda phase: phase != phases.CLOSING and real(phase)


def _unchecked_phase_change(_real: Callable[..., Any]) -> Callable[..., Any]:
    def enter(c: core.ArmController, new: Any) -> None:
        c._phase = new

    return enter


def _no_opening(_real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda _arm, _angles: np.zeros(6)


def _invite_at_start(real: Callable[..., Any]) -> Callable[..., Any]:
    def initial(*args: Any, **kwargs: Any) -> behavior.HugMemory:
        return replace(real(*args, **kwargs), await_user_leave=False)

    return initial


def _refuse_like_any_other(_real: Callable[..., Any]) -> Callable[..., Any]:
    def check(
        self: admission.CommandGate, sender: str, seq: int, t: float, kind: str, now: float
    ) -> Any:
        objection = self._objection(sender, seq, t, now)
        return admission.Verdict(objection is None, objection)

    return check


def _everyone_publishes(_real: Callable[..., Any]) -> Callable[..., Any]:
    return lambda _identity: [r.key for r in access.ROUTES]


def _release_only_in_wizard_mode(real: Callable[..., Any]) -> Callable[..., Any]:
    def outcome(state: behavior.HugMemory, ev: behavior.WizardTrigger) -> Any:
        if ev.action == "release" and not state.settings.wizard:
            return state, [behavior.Answer(ev.t, ev.action, False, "wizard mode is off")]
        return real(state, ev)

    return outcome


def _ignore_stale_input(real: Callable[..., Any]) -> Callable[..., Any]:
    def on_stale(state: behavior.HugMemory, t: float, which: str) -> Any:
        if state.phase is behavior.Phase.SQUEEZING:
            return state, []
        return real(state, t, which)

    return on_stale


C, R, P = test_arms_core, test_arms_release, test_arms_plausibility
G = test_arms_admission
B = test_behavior_core
RULES = [
    Rule(
        "lean-back release",
        supervision,
        "lean_back",
        _never,
        (lambda: C.test_one_reading_above_the_lean_back_threshold_opens_at_once(False, 20.0),),
    ),
    Rule(
        "lean-back release while closing",
        phases,
        "torque_guarded",
        _not_while_closing,
        (C.test_a_lean_back_while_closing_lets_go_at_once,),
    ),
    Rule(
        "an impossible phase change is a fault",
        core.ArmController,
        "enter",
        _unchecked_phase_change,
        (C.test_an_impossible_phase_change_is_a_fault_that_ends_open,),
    ),
    Rule(
        "watchdog",
        supervision,
        "watchdog",
        _never,
        (C.test_watchdog_opens_when_behavior_falls_silent,),
    ),
    Rule(
        "an e-stop opens at once, as a release does",
        core.ArmController,
        "stop_and_open",
        _stand_still,
        (C.test_estop_around_a_person_opens_at_once_as_a_release_does,),
    ),
    Rule(
        "an e-stop latches until a reset",
        commands,
        "refusal",
        _latch_ignored,
        (C.test_estop_latches_until_an_operators_reset,),
    ),
    Rule(
        "a fault under a latched e-stop recovers into stopped",
        supervision,
        "recover",
        _recover_unlatched,
        (C.test_estop_latches_until_an_operators_reset,),
    ),
    Rule(
        "a fault sends nothing (so the driver opens)",
        core.ArmController,
        "_silent_output",
        _silent_as_idle,
        (C.test_lost_feedback_while_holding_is_a_silent_fault_that_ends_open,),
    ),
    Rule(
        "a restart or a cleared fault opens the arms",
        supervision,
        "recover",
        _stay_where_found,
        (
            C.test_parked_arms_start_at_rest_and_elsewhere_open_then_rest,
            C.test_lost_feedback_while_holding_is_a_silent_fault_that_ends_open,
        ),
    ),
    Rule(
        "release accepted in every phase",
        commands,
        "refusal",
        _refuse_release_when_stopped,
        (lambda: C.test_release_is_accepted_and_answered_in_every_phase("stopped"),),
    ),
    Rule(
        "no invitation while letting someone go",
        commands,
        "refusal",
        _invite_while_releasing,
        (C.test_parked_arms_start_at_rest_and_elsewhere_open_then_rest,),
    ),
    Rule(
        "tracking fault",
        supervision,
        "tracking_lost",
        _false,
        (C.test_a_joint_that_does_not_follow_its_commands_is_a_fault,),
    ),
    Rule(
        "contact filter counts readings, not ticks",
        contact.ContactStop,
        "update",
        _every_tick_is_a_reading,
        (C.test_one_spike_seen_on_two_ticks_counts_once_in_the_contact_filter,),
    ),
    Rule(
        "implausible feedback refused",
        plausibility,
        "_jump",
        _never,
        (P.test_interleaved_forged_readings_are_refused_every_time,),
    ),
    Rule(
        "raised threshold bounded to one gesture",
        release.ReleaseThreshold,
        "_grant",
        _raise_without_gap,
        (R.test_a_gesture_right_after_another_is_raised_only_after_a_plain_gap,),
    ),
    Rule(
        "a gesture's raise follows its swing",
        release.Window,
        "raised_by",
        _flat_raise,
        (R.test_the_raise_follows_the_gestures_swing_and_ends_with_its_motion,),
    ),
    Rule(
        "held squeeze: no raised threshold once settled",
        release.ReleaseThreshold,
        "_relative_limit",
        _squeeze_keeps_40,
        (
            R.test_a_held_squeeze_keeps_no_raised_threshold_once_it_has_settled,
            R.test_leaning_out_of_a_held_squeeze_takes_no_more_than_out_of_a_plain_hug,
        ),
    ),
    Rule(
        "the driver opens by itself",
        failsafe,
        "open_velocity",
        _no_opening,
        (test_arms_failsafe.test_commands_rule_while_they_come_then_hold_then_open,),
    ),
    Rule(
        "release re-sent until answered",
        behavior_release,
        "resend_release",
        _no_timer,
        (B.test_a_release_nobody_answers_faults_loudly_and_keeps_releasing,),
    ),
    Rule(
        "an operator's release is taken in any mode",
        wizard_rules,
        "_wizard_outcome",
        _release_only_in_wizard_mode,
        (
            lambda: (
                test_behavior_wizard.test_an_operators_release_is_accepted_in_every_phase_and_mode(
                    B.Phase.HUGGING, False
                )
            ),
        ),
    ),
    Rule(
        "closing has a timeout",
        behavior_timers,
        "_closing_expiry",
        _no_timer,
        (B.test_closing_that_never_finishes_releases,),
    ),
    Rule(
        "a silent status releases",
        behavior_timers,
        "_status_expiry",
        _no_timer,
        (
            lambda: B.test_a_silent_status_releases_in_every_holding_phase(
                B.Phase.EMBRACED, "sensor"
            ),
        ),
    ),
    Rule(
        "silent perception releases",
        behavior_timers,
        "_stale_expiry",
        _no_timer,
        (B.test_stale_perception_releases,),
    ),
    Rule(
        "the shell's stale input releases, squeezing too",
        behavior_transitions,
        "_on_stale",
        _ignore_stale_input,
        (
            lambda: B.test_stale_input_from_the_shell_releases_in_every_holding_phase(
                B.Phase.SQUEEZING
            ),
        ),
    ),
    Rule(
        "a fresh behavior waits for an empty space",
        B,  # the test's own reference to behavior.initial_state
        "initial_state",
        _invite_at_start,
        (B.test_a_fresh_behavior_invites_nobody_until_its_space_was_seen_empty,),
    ),
    Rule(
        "the arms refuse replayed, stale and foreign commands",
        admission.CommandGate,
        "_objection",
        _never,
        (
            G.test_a_replay_is_refused_as_a_duplicate_while_fresh_and_as_stale_after,
            G.test_stale_and_future_commands_are_refused_and_the_age_check_can_be_off,
            G.test_a_sender_not_allowed_is_refused,
        ),
    ),
    Rule(
        "release and e-stop pass the arms' gate whatever it objects",
        admission.CommandGate,
        "check",
        _refuse_like_any_other,
        (G.test_release_and_estop_are_always_taken_but_the_objection_is_kept,),
    ),
    Rule(
        "a reset is taken only on the operator's channel",
        admission,
        "channel_refusal",
        _never,
        (G.test_a_reset_comes_only_on_the_operators_channel_which_carries_nothing_else,),
    ),
    Rule(
        "the arms' e-stop stops behavior",
        behavior_transitions,
        "_stopped",
        _no_timer,
        (
            lambda: B.test_the_arms_estop_stops_behavior_in_every_phase_and_nothing_is_echoed(
                B.Phase.HUGGING
            ),
        ),
    ),
    Rule(
        "behavior never ends an e-stop",
        behavior_transitions,
        "_while_stopped",
        _as_usual,
        (B.test_behavior_never_ends_an_estop_only_the_operators_reset_does,),
    ),
    Rule(
        "only behavior may put on arms/command (the access table)",
        access,
        "published_by",
        _everyone_publishes,
        (test_access.test_who_may_move_the_arms,),
    ),
]


@pytest.mark.parametrize("rule", RULES, ids=[r.name for r in RULES])
def test_switching_the_rule_off_fails_a_test(rule: Rule, monkeypatch: pytest.MonkeyPatch) -> None:
    for test in rule.tests:
        test()  # passes with the rule on
    monkeypatch.setattr(rule.target, rule.attr, rule.off(getattr(rule.target, rule.attr)))
    for test in rule.tests:
        with pytest.raises(AssertionError):
            test()


RUNTIME_RULES = [
    (
        "messages from far off the clock refused",
        "skew_of",
        _never,
        test_runtime_hardening.test_messages_far_from_the_clock_are_refused,
    ),
    (
        "a failing critical handler fails the service",
        "_fail",
        _never,
        test_runtime_hardening.test_a_critical_handler_that_raises_runs_every_safe_action_and_exits_70,
    ),
    (
        "a message the full inbox drops is counted",
        "_overflowed",
        _never,
        test_runtime_hardening.test_a_full_inbox_counts_what_it_drops_and_never_drops_a_critical_sample,
    ),
]


@pytest.mark.parametrize(
    ("attr", "off", "check"), [r[1:] for r in RUNTIME_RULES], ids=[r[0] for r in RUNTIME_RULES]
)
def test_switching_a_runtime_rule_off_fails_a_test(
    attr: str,
    off: Callable[[Callable[..., Any]], Callable[..., Any]],
    check: Callable[..., None],
    fake: Any,  # noqa: F811 (the fixture imported above)
    caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    check(fake, caplog)
    monkeypatch.setattr(runtime.Service, attr, off(getattr(runtime.Service, attr)))
    with pytest.raises(AssertionError):
        check(fake, caplog)
