"""The behavior shell's pure half: messages ↔ events, the clock, readiness, settings, speech.

One file for everything between the bus and the core, section by section in the order the
shell uses them; each section is short, and they share the message builders of
tests/helpers/behavior_world.py.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import pytest

from common import messages as msg
from common.cli import main
from common.config import ConfigError, Source, load
from common.keys import Keys
from services.behavior import core, eq3, mapping
from services.behavior.rules import CONVENIENCES, HugRules
from services.behavior.settings import (
    RULE_FIELDS,
    BehaviorSettings,
    build_model,
    hug_rules,
    prepare,
)
from services.behavior.shell import BehaviorShell
from tests.helpers.behavior_world import (
    arm_event,
    chest_status,
    contact_event,
    gesture_estimate,
    service_status,
    user_observation,
)

pytestmark = pytest.mark.unit

PAPER = eq3.load_model()

# ---------------------------------------------------------------------------- messages → events


def test_contact_on_counts_as_a_baseline_only_when_perception_has_one() -> None:
    on = msg.ContactEvent(seq=1, t=5.0, on=True, baseline_pa=101_000.0, baseline_mic=12.0)
    early = msg.ContactEvent(seq=2, t=5.5, on=True, baseline_pa=None, baseline_mic=None)
    off = msg.ContactEvent(seq=3, t=6.0, on=False, baseline_pa=None, baseline_mic=None)
    assert mapping.contact_event(on) == core.ContactOn(5.0, has_baseline=True)
    assert mapping.contact_event(early) == core.ContactOn(5.5, has_baseline=False)
    assert mapping.contact_event(off) == core.ContactOff(6.0)


def test_gesture_estimate_keeps_label_time_and_probabilities() -> None:
    m = msg.GestureEstimate(
        seq=9,
        t=7.25,
        window_end_seq=400,
        label="pat",
        probabilities=(0.1, 0.2, 0.6, 0.1),
        latency_ms=3.0,
        gap=False,
    )
    event = mapping.gesture_event(m)
    assert event == core.GestureDetected(
        7.25, "pat", {"hold": 0.1, "rub": 0.2, "pat": 0.6, "squeeze": 0.1}
    )


def _user(present: bool) -> msg.UserObservation:
    return user_observation(1, 3.0, present, approaching=present, height_m=1.71, distance_m=1.2)


def test_user_observation_maps_to_user_seen_or_gone() -> None:
    assert mapping.user_event(_user(True)) == core.UserSeen(
        3.0,
        True,
        distance_m=1.2,
        height_m=1.71,
        approaching=True,
        in_personal_space=True,
        track_id=1,
    )
    assert mapping.user_event(_user(False)) == core.UserGone(3.0)


@pytest.mark.parametrize("kind", msg.ARM_EVENT_KINDS)
def test_every_arm_event_kind_reaches_the_core(kind: str) -> None:
    m = msg.ArmEvent(seq=1, t=2.0, command_id="abc-b3", kind=kind, detail={"reason": "torque"})
    assert mapping.arm_event(m) == core.ArmsReport(2.0, kind, {"reason": "torque"})  # type: ignore[arg-type]


@pytest.mark.parametrize("action", msg.WIZARD_ACTIONS)
def test_wizard_requests_map_to_triggers(action: str) -> None:
    m = msg.WizardRequest(seq=1, t=4.0, action=action, operator="ana")
    assert mapping.wizard_event(m) == core.WizardTrigger(4.0, action, "ana")  # type: ignore[arg-type]
    assert set(msg.WIZARD_ACTIONS) == set(core.WIZARD_ACTIONS)


def test_chest_problems_are_named() -> None:
    assert mapping.chest_problem(chest_status(1, 1.0)) is None
    assert "disconnected" in str(mapping.chest_problem(chest_status(1, 1.0, connected=False)))
    assert "22.5 Hz" in str(mapping.chest_problem(chest_status(1, 1.0, rate_low=True)))
    assert "high (90.0 Hz)" in str(mapping.chest_problem(chest_status(1, 1.0, rate_high=True)))


@pytest.mark.parametrize(
    "bad", [{"connected": False}, {"rate_low": True}, {"rate_high": True}], ids=str
)
def test_a_chest_problem_is_stale_input_to_the_core(bad: dict[str, bool]) -> None:
    assert mapping.chest_event(chest_status(1, 1.5, **bad)) == core.StaleInput(1.5, "chest")
    assert mapping.chest_event(chest_status(2, 2.0)) is None


# --------------------------------------------------------------------------- commands → messages


def test_arm_commands_get_a_unique_id_per_run_and_sequence() -> None:
    c = core.MoveArms(8.0, "embrace", {"height_m": 1.7})
    a = mapping.arm_command_message(c, 1, "f00d01")
    b = mapping.arm_command_message(c, 2, "f00d01")
    other_run = mapping.arm_command_message(c, 1, "beef02")
    assert len({a.id, b.id, other_run.id}) == 3
    assert (a.seq, a.t, a.kind, a.params) == (1, 8.0, "embrace", {"height_m": 1.7})
    assert msg.ArmCommand.decode(a.encode()) == a


def test_release_reason_travels_in_the_params() -> None:
    m = mapping.arm_command_message(core.MoveArms(1.0, "release", {"reason": "torque"}), 5, "r")
    assert m.params == {"reason": "torque"} and m.kind == "release"


def test_speech_and_state_messages() -> None:
    speech = mapping.speech_message(core.Say(1.0, core.INVITE_TEXT), 3)
    assert speech == msg.Speech(seq=3, t=1.0, text="Can I have a hug, please?")
    state = mapping.state_message(core.StateChanged(2.0, core.Phase.HUGGING, "baseline_taken"), 4)
    assert state == msg.BehaviorState(seq=4, t=2.0, state="hugging", reason="baseline_taken")
    assert msg.BehaviorState.decode(state.encode()) == state


def _decision_from_a_hug(label: eq3.Gesture) -> core.Decision:
    b = core.Behavior(PAPER, HugRules(stale_after_s=0.0), seed=4)
    events: list[core.Event] = [
        core.ServicesReady(0.0),
        core.UserGone(0.5),  # the personal space seen empty once
        core.UserSeen(0.9, True, 2.5, 1.7, False, True),  # invited
        core.UserSeen(1.0, True, 2.5, 1.7, False, True),  # standing, thinking it over
        core.UserSeen(1.1, True, 1.0, 1.7, True, True),  # walked in, inside reach: consent
        core.ArmsReport(3.0, "closed"),
        core.ContactOn(4.0, has_baseline=True),
        core.GestureDetected(4.2, label),
    ]
    out = [c for e in events for c in b.handle(e)]
    [decision] = [c for c in out if isinstance(c, core.Decision)]
    return decision


@pytest.mark.parametrize("label", ["rub", "pat", "squeeze"])
def test_a_decision_record_carries_eq3_and_replays(label: eq3.Gesture) -> None:
    d = _decision_from_a_hug(label)
    m = mapping.decision_message(d, 7)
    assert msg.BehaviorDecision.decode(m.encode()) == m
    expected = PAPER.probabilities(label)
    assert m.probabilities == tuple(expected[g] for g in eq3.GESTURES)  # hold, rub, pat, squeeze
    assert (m.trigger, m.index, m.draw, m.chosen) == (label, 0, d.draw, d.chosen)
    replay = dict(zip(eq3.GESTURES, m.probabilities, strict=True))
    assert eq3.choose(replay, m.draw) == m.chosen


def test_an_excluded_gesture_is_listed_and_has_no_mass() -> None:
    d = core.Decision(
        1.0, "rub", PAPER.probabilities("rub", ("squeeze",)), 0.5, "rub", ("squeeze",), "layered", 3
    )
    m = mapping.decision_message(d, 1)
    assert m.excluded == ("squeeze",) and m.probabilities[3] == 0.0 and m.mode == "layered"
    assert math.isclose(sum(m.probabilities), 1.0)


# ----------------------------------------------------------------------------------- the clock


def test_clock_runs_on_the_wall_clock_until_a_message_arrives() -> None:
    clock = mapping.MessageClock(start_t=1000.0, start_mono=50.0)
    assert clock.now(50.0) == 1000.0
    assert clock.now(52.5) == 1002.5


def test_clock_follows_the_latest_message_time_through_silence() -> None:
    clock = mapping.MessageClock(start_t=1000.0, start_mono=50.0)
    clock.observe(1000.2, 50.1)  # latency 0.1 s: message time is behind the wall clock
    assert math.isclose(clock.now(51.1), 1000.2 + 1.0)
    clock.observe(1000.9, 51.3)
    assert math.isclose(clock.now(53.3), 1000.9 + 2.0)


def test_clock_never_goes_backwards() -> None:
    clock = mapping.MessageClock(start_t=9.9, start_mono=0.0)
    clock.observe(10.0, 0.0)
    assert clock.now(0.5) == 10.5
    clock.observe(10.1, 0.5)  # newer, but with more latency than the last
    assert clock.now(0.5) == 10.5
    clock.observe(9.0, 0.6)  # an old message does not rewind
    assert clock.now(0.7) >= 10.5


def test_a_replay_sets_its_own_time_line() -> None:
    """Recorded times far behind the wall clock: the first message wins, not the wall."""
    clock = mapping.MessageClock(start_t=2_000_000_000.0, start_mono=0.0)
    clock.now(0.1)
    clock.observe(1_600_000_000.0, 0.2)
    assert math.isclose(clock.now(1.2), 1_600_000_001.0)


def test_one_message_from_the_future_cannot_poison_the_clock() -> None:
    """A SensorStatus stamped 9e10 once pushed the clock ahead for good: every invitation
    timed out at once."""
    clock = mapping.MessageClock(start_t=1000.0, start_mono=50.0)
    clock.observe(1000.1, 50.1)
    assert not clock.observe(9e10, 50.2)
    assert math.isclose(clock.now(50.3), 1000.3)
    assert clock.observe(1000.35, 50.4)
    assert math.isclose(clock.now(51.4), 1001.35)
    assert clock.refused == 1 and clock.reanchors == 0


def test_not_even_as_the_first_message_of_the_clock() -> None:
    clock = mapping.MessageClock(start_t=1000.0, start_mono=50.0)
    assert not clock.observe(9e10, 50.0)
    assert math.isclose(clock.now(51.0), 1001.0)
    clock.observe(1000.9, 51.0)
    assert math.isclose(clock.now(52.0), 1001.9)


def test_messages_that_agree_on_a_time_line_ahead_move_the_clock_there() -> None:
    """Not one message, but several in a row, in order: a clock that was really behind (the
    host suspended, a replay skipping a long silence)."""
    clock = mapping.MessageClock(start_t=1000.0, start_mono=0.0)
    clock.observe(1000.0, 0.0)
    assert [clock.observe(4600.0 + k * 0.1, 0.1 + k * 0.1) for k in range(3)] == [
        False,
        False,
        True,
    ]
    assert math.isclose(clock.now(0.3), 4600.2) and clock.reanchors == 1
    assert clock.observe(4600.3, 0.4) and math.isclose(clock.now(0.5), 4600.4)


def test_interleaved_bad_messages_never_take_over_the_clock() -> None:
    clock = mapping.MessageClock(start_t=1000.0, start_mono=0.0)
    for k in range(50):
        clock.observe(1000.0 + k * 0.1, k * 0.1)
        clock.observe(9e10 + k * 0.1, k * 0.1 + 0.05)
    assert math.isclose(clock.now(5.0), 1005.0) and clock.reanchors == 0


@pytest.mark.parametrize("speed", [1.0, 20.0, 1000.0])
def test_a_replay_at_any_speed_drives_the_clock(speed: float) -> None:
    """A recording played fast: message time runs ahead of monotonic time, message by
    message, and the clock follows it (SensorStatus every recorded second, say)."""
    clock = mapping.MessageClock(start_t=2_000_000_000.0, start_mono=0.0)
    for k in range(100):
        assert clock.observe(1_600_000_000.0 + k, 1.0 + k / speed)
    assert math.isclose(clock.now(1.0 + 99 / speed), 1_600_000_099.0)
    assert clock.refused == 0


# ---------------------------------------------------------------------------------- readiness


def test_ready_when_every_needed_service_is_alive_and_lost_when_one_goes() -> None:
    r = mapping.Readiness.of(("perception", "vision", "arms"))
    assert r.update("behavior", True) is None  # not needed: ignored
    assert r.update("perception", True) is None
    assert r.update("vision", True) is None
    assert r.missing == ["arms"]
    assert r.update("arms", True) == "ready"
    assert r.update("arms", True) is None  # a repeated token changes nothing
    assert r.update("sensor", False) is None
    assert r.update("vision", False) == "lost"
    assert r.update("perception", False) is None  # already not ready
    assert r.update("vision", True) is None
    assert r.update("perception", True) == "ready"


def _arms_status(phase: str, fault: str = "") -> msg.ServiceStatus:
    return service_status(1, 1.0, "arms", phase=phase, **({"fault": fault} if fault else {}))


def test_alive_arms_waiting_for_their_driver_do_not_make_the_set_ready() -> None:
    """The start-up race: the arms' token is up before their driver's first feedback; an
    invitation then would be refused while the visitor hears it."""
    r = mapping.Readiness.of(("perception", "vision", "arms"), gated=("arms",))
    for name in ("perception", "vision", "arms"):
        assert r.update(name, True) is None
    assert r.waiting == {"arms": "no status yet"}
    waiting = mapping.arms_problem(_arms_status("fault", "waiting for joint feedback"))
    assert waiting == "fault: waiting for joint feedback"
    assert r.status("arms", waiting) is None and not r.ready
    assert r.status("arms", mapping.arms_problem(_arms_status("rest"))) == "ready"
    assert r.status("arms", waiting) is None and r.ready  # later faults come as ArmEvents
    assert r.update("arms", False) == "lost"
    assert r.update("arms", True) is None  # a new arms process must say so again
    assert r.status("arms", None) == "ready"


def test_only_a_fault_keeps_the_arms_waiting() -> None:
    assert mapping.arms_problem(_arms_status("stopped")) is None  # it waits for our rest
    assert mapping.arms_problem(_arms_status("embraced")) is None
    bare = replace(_arms_status("rest"), detail={})
    assert mapping.arms_problem(bare) is None


def test_nothing_needed_is_ready_at_once_and_only_once() -> None:
    r = mapping.Readiness.of(())
    assert r.check() and not r.check()


# ----------------------------------------------------------------------------------- settings


def _settings(env: dict[str, str] | None = None, **over: str) -> BehaviorSettings:
    source = Source(env=env or {}, overrides={"behavior": over}, overrides_are_text=True)
    return load(BehaviorSettings, "behavior", source)


def test_defaults_are_the_cores_defaults_with_the_papers_model() -> None:
    s = _settings()
    assert hug_rules(s) == HugRules()
    assert build_model(s) == PAPER
    assert s.needed == ("perception", "vision", "arms")
    assert not s.wizard and s.tick_hz >= 10


def test_paper_mode_is_huggiebot_3_exactly_unless_overridden() -> None:
    assert hug_rules(_settings(paper_mode="true")) == HugRules.paper()
    guarded = hug_rules(_settings(paper_mode="true", regrip_guard_s="0.3"))
    assert guarded == replace(HugRules.paper(), regrip_guard_s=0.3)


def test_zero_turns_a_safeguard_off_and_none_is_the_modes_default() -> None:
    off = hug_rules(
        _settings(
            regrip_guard_s="0", invite_timeout_s="0", stale_after_s="0", contact_timeout_s="0"
        )
    )
    assert [getattr(off, n) for n in CONVENIENCES] == [0.0, 0.0, 0.0, 0.0]
    assert [getattr(off, n) for n in CONVENIENCES] == [
        getattr(HugRules.paper(), n) for n in CONVENIENCES
    ]
    c = hug_rules(_settings(invite_timeout_s="12", stale_after_s="2.5"))
    assert (c.invite_timeout_s, c.stale_after_s) == (12.0, 2.5)
    assert (c.regrip_guard_s, c.contact_timeout_s) == (0.5, 10.0)  # not set: the mode's


def test_the_sections_rule_settings_are_the_cores_fields_with_its_defaults() -> None:
    """One shape: every rule setting is a HugRules field of the same name; not set (None) it
    takes the mode's value, and a set one has the core's default."""
    section, rules = fields(BehaviorSettings), {f.name for f in fields(HugRules)}
    shell_only = {"ratings", "eta", "m", "seed", "needed", "paper_mode", "tick_hz"}
    assert set(RULE_FIELDS) == {f.name for f in section} - shell_only
    assert set(RULE_FIELDS) <= rules
    for f in section:
        if f.name in RULE_FIELDS:
            assert f.default in (None, getattr(HugRules(), f.name)), f.name
    assert {f.name for f in section if f.default is None} - shell_only == set(CONVENIENCES)
    assert all(v is not None for v in vars(HugRules()).values())  # the core has no None


def test_the_safety_rules_are_settings_and_stay_on_in_paper_mode() -> None:
    env = {
        "HUGGIEBOT_BEHAVIOR_CLOSING_TIMEOUT_S": "12",
        "HUGGIEBOT_BEHAVIOR_RELEASE_RETRY_S": "0.25",
        "HUGGIEBOT_BEHAVIOR_RELEASE_ACK_TIMEOUT_S": "2",
        "HUGGIEBOT_BEHAVIOR_FAULT_RETRY_S": "0.5",
        "HUGGIEBOT_BEHAVIOR_FAULT_HOLD_S": "3",
        "HUGGIEBOT_BEHAVIOR_STATUS_STALE_S": "4",
        "HUGGIEBOT_BEHAVIOR_HOLD_NEEDS": "sensor,arms",
    }
    c = hug_rules(_settings(env))
    assert (c.closing_timeout_s, c.release_retry_s, c.release_ack_timeout_s) == (12.0, 0.25, 2.0)
    assert (c.fault_retry_s, c.fault_hold_s, c.status_stale_s) == (0.5, 3.0, 4.0)
    assert c.hold_needs == ("sensor", "arms")
    paper = hug_rules(_settings(env, paper_mode="true"))
    assert (paper.closing_timeout_s, paper.hold_needs) == (12.0, ("sensor", "arms"))
    assert paper.stale_after_s == 0.0  # the convenience is off, the safety rules are not


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"closing_timeout_s": "0"}, "--closing-timeout-s"),
        ({"release_retry_s": "0"}, "--release-retry-s"),
        ({"status_stale_s": "0.1"}, "--status-stale-s"),
        ({"hold_needs": "Sensor!"}, "service name"),
    ],
)
def test_the_safety_rules_cannot_be_turned_off(over: dict[str, str], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        _settings(None, **over)


def test_settings_come_from_the_environment() -> None:
    s = _settings(
        {
            "HUGGIEBOT_BEHAVIOR_WIZARD": "yes",
            "HUGGIEBOT_BEHAVIOR_NEEDED": "perception,arms,wizard",
            "HUGGIEBOT_BEHAVIOR_SEED": "42",
            "HUGGIEBOT_BEHAVIOR_M": "inf",
        }
    )
    assert s.wizard and hug_rules(s).wizard
    assert s.needed == ("perception", "arms", "wizard") and s.seed == 42
    assert math.isinf(build_model(s).m)
    assert prepare(s).seed == 42 and prepare(_settings()).seed >= 0


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"tick_hz": "2"}, "--tick-hz"),
        ({"wizard": "maybe"}, "true or false"),
        ({"needed": "Perception!"}, "service name"),
        ({"regrip_guard_s": "-1"}, "--regrip-guard-s"),
        ({"seed": "x"}, "integer"),
    ],
)
def test_bad_settings_fail_with_the_setting_named(over: dict[str, str], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        _settings(None, **over)


def test_eta_and_m_overrides_change_the_model() -> None:
    model = build_model(_settings(eta="4", m="1"))
    assert (model.eta, model.m) == (4.0, 1.0)
    assert model.ratings == PAPER.ratings
    with pytest.raises(ConfigError, match="eta"):
        build_model(_settings(eta="9.9"))  # no row has a rating above 9.9


def test_a_bad_ratings_file_fails_naming_file_and_problem(tmp_path: Path) -> None:
    bad = tmp_path / "lab.json"
    rows = {a: dict.fromkeys(eq3.GESTURES, 7.0) for a in eq3.GESTURES}
    rows["pat"]["squeeze"] = "x"  # type: ignore[assignment]
    bad.write_text(json.dumps({"ratings": rows}))
    with pytest.raises(ConfigError, match=r"lab\.json.*squeeze.*not a number"):
        build_model(_settings(ratings=str(bad)))
    with pytest.raises(ConfigError, match="cannot be read"):
        build_model(_settings(ratings=str(tmp_path / "missing.json")))


def test_a_lab_swaps_the_ratings_file(tmp_path: Path) -> None:
    lab = tmp_path / "lab.json"
    rows = {a: {g: (9.0 if g == "pat" else 1.0) for g in eq3.GESTURES} for a in eq3.GESTURES}
    lab.write_text(json.dumps({"source": "a test lab", "eta": 5, "m": 3, "ratings": rows}))
    model = build_model(_settings(ratings=str(lab)))
    assert all(model.probabilities(a)["pat"] == 1.0 for a in eq3.GESTURES)


# --------------------------------------------------------------------------------- the table


def test_table_command_prints_eq3(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["behavior", "table"]) == 0
    out = capsys.readouterr().out
    assert "eta=5, m=3" in out
    assert "rub                      0.01     0.30     0.14     0.55" in out
    assert main(["behavior", "table", "--m", "0"]) == 0
    assert "hold                     0.25     0.25     0.25     0.25" in capsys.readouterr().out


def test_table_command_refuses_a_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["behavior", "table", "--ratings", str(bad)]) == 2
    assert "bad.json" in capsys.readouterr().err


# ------------------------------------------------------------------ the shell, without a bus


@dataclass
class FakePublisher:
    key: str
    critical: bool
    sent: list[Any] = field(default_factory=list)
    seq: int = 0

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def put(self, m: Any) -> None:
        self.sent.append(m)


@dataclass
class FakeService:
    """Records what the shell declares, as the runtime would take it."""

    name: str = "behavior"
    keys: Keys = field(default_factory=lambda: Keys("huggie"))
    publishers: dict[str, FakePublisher] = field(default_factory=dict)
    subscriptions: dict[str, tuple[Callable[..., None], bool]] = field(default_factory=dict)
    timers: list[tuple[float, Callable[[], None], bool]] = field(default_factory=list)
    watchers: list[bool] = field(default_factory=list)
    safe_actions: list[Callable[[str], None]] = field(default_factory=list)
    starts: list[Callable[[], None]] = field(default_factory=list)
    status_detail: Callable[[], dict[str, Any]] = dict

    def publisher(
        self, key: str, _type: type, *, critical: bool = False, first_seq: int = 0
    ) -> FakePublisher:
        self.publishers[key] = FakePublisher(key, critical)
        return self.publishers[key]

    def subscribe(
        self, key: str, _type: type, handler: Callable[..., None], *, critical: bool = False
    ) -> None:
        self.subscriptions[key] = (handler, critical)

    def every(self, period_s: float, fn: Callable[[], None], *, critical: bool = False) -> None:
        self.timers.append((period_s, fn, critical))

    def watch_alive(
        self, _handler: Callable[[str, bool], None], pattern: str = "*", *, critical: bool = False
    ) -> None:
        self.watchers.append(critical)

    def on_failure(self, fn: Callable[[str], None]) -> None:
        self.safe_actions.append(fn)

    def on_start(self, fn: Callable[[], None]) -> None:
        self.starts.append(fn)

    def stop(self) -> None:
        pass


class Clock:
    def __init__(self) -> None:
        self.mono = 100.0

    def __call__(self) -> float:
        return self.mono


def _shell(wizard: bool = False, **rules: Any) -> tuple[BehaviorShell, FakeService, Clock]:
    service, clock = FakeService(), Clock()
    prepared = prepare(BehaviorSettings(seed=1, needed=(), wizard=wizard, **rules))
    shell = BehaviorShell(
        service,  # type: ignore[arg-type]
        prepared,
        mono=clock,
        wall=lambda: 1_700_000_000.0 + clock.mono,
        run_id="abc123",
    )
    return shell, service, clock


def test_what_keeps_a_person_safe_is_critical() -> None:
    shell, service, _ = _shell(wizard=True)
    k = service.keys
    critical = {key for key, (_, crit) in service.subscriptions.items() if crit}
    assert critical == {
        k.arms_event,
        k.perception_contact,
        k.perception_gesture,
        k.chest_status,
        k.status(),
        k.heartbeat("perception"),
        k.behavior_wizard,
    }
    assert not service.subscriptions[k.vision_user][1]
    assert service.watchers == [True]
    assert [(period, crit) for period, _, crit in service.timers] == [(0.05, True)]
    assert service.publishers[k.arms_command].critical
    assert service.publishers[k.behavior_wizard_reply].critical
    assert service.publishers[k.heartbeat("behavior")].critical
    assert service.safe_actions == [shell.safe_release]


def test_the_safe_action_releases_without_the_core() -> None:
    shell, service, _ = _shell()

    def broken(_event: core.Event) -> tuple[core.Command, ...]:
        raise RuntimeError("the core is what is broken")

    shell.behavior.handle = broken  # type: ignore[method-assign]
    shell.safe_release("critical handler failed")
    [m] = service.publishers[service.keys.arms_command].sent
    assert isinstance(m, msg.ArmCommand)
    assert (m.kind, m.params, m.id) == ("release", {"reason": "behavior_failure"}, "abc123-b1")


@pytest.mark.parametrize("wizard", [True, False])
def test_every_operator_request_is_answered_on_the_bus(wizard: bool) -> None:
    shell, service, _ = _shell(wizard=wizard)
    handler, _ = service.subscriptions[service.keys.behavior_wizard]
    replies = service.publishers[service.keys.behavior_wizard_reply].sent
    arms = service.publishers[service.keys.arms_command].sent
    for seq, action in enumerate(("rub", "release"), start=7):
        handler(msg.WizardRequest(seq=seq, t=1_700_000_000.5, action=action, operator="ana"), "")
    rub, release = replies
    assert (rub.request_seq, rub.operator, rub.action, rub.accepted) == (7, "ana", "rub", False)
    assert rub.reason == ("not in a hug (state idle)" if wizard else "wizard mode is off")
    assert (release.request_seq, release.action, release.accepted) == (8, "release", True)
    assert "nothing was held" in release.reason
    assert [m.kind for m in arms] == ["release"]  # taken in either mode
    assert shell.request is None


def test_statuses_of_hold_needs_reach_the_core_and_our_own_is_skipped() -> None:
    shell, _, _ = _shell()
    for name in ("sensor", "vision", "behavior"):
        shell.on_status(service_status(1, 1_700_000_100.0, name), f"huggie/status/{name}")
    assert shell.behavior.state.status_seen == (("sensor", 1_700_000_100.0),)
    assert shell.handled == 1


def test_the_heartbeat_follows_the_ticks_at_most_every_tenth_of_a_second() -> None:
    shell, service, clock = _shell()
    beats = service.publishers[service.keys.heartbeat("behavior")].sent
    for _ in range(10):  # one second of 20 Hz Ticks
        shell.tick()
        clock.mono += 0.05
    assert len(beats) == 5
    assert [b.handled for b in beats] == [1, 3, 5, 7, 9]  # every Tick is an event handled
    assert {b.service for b in beats} == {"behavior"}
    assert [b.seq for b in beats] == [1, 2, 3, 4, 5]


def test_no_heartbeat_when_the_core_raises() -> None:
    shell, service, _ = _shell()

    def broken(_event: core.Event) -> tuple[core.Command, ...]:
        raise RuntimeError("bug")

    shell.behavior.handle = broken  # type: ignore[method-assign]
    with pytest.raises(RuntimeError):
        shell.tick()
    assert not service.publishers[service.keys.heartbeat("behavior")].sent


def test_a_status_stamped_in_the_future_cannot_hide_a_silent_service() -> None:
    """The clock refuses a time far ahead; the shell then gives the core the clock's now, so
    the status still counts once, but its bad stamp does not keep the service fresh."""
    shell, _, clock = _shell()
    now = shell.clock.now(clock.mono)
    shell.on_status(service_status(1, now + 60.0, "sensor"), "huggie/status/sensor")
    [(name, seen)] = shell.behavior.state.status_seen
    assert name == "sensor" and seen < now + 1.0
    clock.mono += 3.0
    assert core.silent_services(shell.behavior.state, shell.clock.now(clock.mono)) == ("sensor",)


def _into_a_hug(shell: BehaviorShell, service: FakeService) -> float:
    """Through the shell's own handlers, as the bus would call them; the time it took hold."""
    k, t = service.keys, shell.wall()
    on = {key: handler for key, (handler, _) in service.subscriptions.items()}
    shell.start()  # nothing needed: ready at once
    for dt, present in ((0.1, False), (0.2, True), (0.3, True)):
        on[k.vision_user](user_observation(1, t + dt, present, distance_m=2.5), "")
    on[k.vision_user](user_observation(2, t + 0.4, True, approaching=True, distance_m=1.0), "")
    on[k.arms_event](arm_event(3, t + 0.5, "closed"), "")
    on[k.perception_contact](contact_event(4, t + 0.6, True), "")
    assert shell.phase is core.Phase.HUGGING
    return t + 0.6


@pytest.mark.parametrize(
    "bad", [{"connected": False}, {"rate_low": True}, {"rate_high": True}], ids=str
)
def test_a_chest_problem_during_a_hug_releases(bad: dict[str, bool]) -> None:
    """The chest board's status reaches the core: unusable chest data lets go at once."""
    shell, service, _ = _shell()
    t = _into_a_hug(shell, service)
    handler, critical = service.subscriptions[service.keys.chest_status]
    arms = service.publishers[service.keys.arms_command].sent
    handler(chest_status(5, t + 0.1), "")
    assert [m.kind for m in arms] == ["invite", "embrace"] and shell.chest_problem is None
    handler(chest_status(6, t + 0.2, **bad), "")
    assert (arms[-1].kind, arms[-1].params) == ("release", {"reason": "stale:chest"})
    assert shell.phase is core.Phase.RELEASING and shell.chest_problem and critical


def test_a_chest_problem_outside_a_hug_moves_nothing() -> None:
    shell, service, _ = _shell()
    handler, _ = service.subscriptions[service.keys.chest_status]
    handler(chest_status(1, shell.wall(), rate_low=True), "")
    assert not service.publishers[service.keys.arms_command].sent
    assert shell.phase is core.Phase.IDLE and "22.5 Hz" in str(shell.chest_problem)


# ------------------------------------------------- the shell's timers, on the fake clock
# The shell's 20 Hz Ticks carry message time (the latest message's time advanced by the
# monotonic clock), so the core's timers run on them: stepped here, they take no wall time.


def _run(shell: BehaviorShell, clock: Clock, seconds: float) -> None:
    """``seconds`` of the shell's 20 Hz Ticks, as its timer would fire them."""
    for _ in range(round(seconds / 0.05)):
        clock.mono += 0.05
        shell.tick()


def _arms(service: FakeService) -> list[msg.ArmCommand]:
    return service.publishers[service.keys.arms_command].sent  # type: ignore[no-any-return]


def _states(service: FakeService) -> list[msg.BehaviorState]:
    return service.publishers[service.keys.behavior_state].sent  # type: ignore[no-any-return]


def test_silent_perception_releases_after_stale_after_s_of_ticks() -> None:
    shell, service, clock = _shell()
    t = _into_a_hug(shell, service)
    on = {key: handler for key, (handler, _) in service.subscriptions.items()}
    on[service.keys.perception_gesture](gesture_estimate(5, t + 0.1, "hold"), "")
    _run(shell, clock, 0.8)
    assert [c.kind for c in _arms(service)] == ["invite", "embrace"]
    _run(shell, clock, 0.8)
    release = next(c for c in _arms(service) if c.kind == "release")
    assert release.params == {"reason": "stale:perception"}
    assert 1.0 <= release.t - (t + 0.1) <= 1.1 + 0.05  # 1 s after the last estimate


def test_an_unanswered_release_is_resent_faults_loudly_and_recovers_at_rest(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The arms never answer: release every 0.5 s, FAULT after 3 s (logged at ERROR), then
    every 1 s; an at_rest ends it, and the way out sends rest."""
    shell, service, clock = _shell()
    t = _into_a_hug(shell, service)
    on = {key: handler for key, (handler, _) in service.subscriptions.items()}
    on[service.keys.perception_contact](contact_event(5, t + 0.1, False), "")
    _run(shell, clock, 0.6)  # the re-grip guard, then the release
    first = next(c for c in _arms(service) if c.kind == "release")
    assert first.params == {"reason": "contact_off"}
    _run(shell, clock, 3.0)
    [fault] = [s for s in _states(service) if s.state == "fault"]
    assert fault.reason == "release_unacknowledged"
    assert any(
        r.levelname == "ERROR" and "state fault (release_unacknowledged)" in r.getMessage()
        for r in caplog.records
    )
    retries = [c for c in _arms(service) if c.kind == "release" and "retry" in c.params]
    assert [c.params["retry"] for c in retries] == list(range(1, len(retries) + 1))
    assert 5 <= len(retries) <= 6 and {c.params["reason"] for c in retries} == {"contact_off"}
    before = len(_arms(service))
    _run(shell, clock, 2.1)
    in_fault = _arms(service)[before:]
    assert [c.params["reason"] for c in in_fault] == ["release_unacknowledged"] * 2
    assert in_fault[1].t - in_fault[0].t == pytest.approx(1.0, abs=0.06)
    assert "rest" not in [c.kind for c in _arms(service)]  # the arms are silent: no way out
    on[service.keys.arms_event](arm_event(6, shell.clock.now(clock.mono), "at_rest"), "")
    _run(shell, clock, 0.1)
    assert (_states(service)[-1].state, _states(service)[-1].reason) == ("idle", "fault_cleared")
    assert (_arms(service)[-1].kind, _arms(service)[-1].params) == (
        "rest",
        {"reason": "fault_cleared"},
    )


def test_an_arm_fault_with_nothing_else_changing_is_left_once_the_arms_are_at_rest() -> None:
    """The reproduced trap: readiness never changes, so only the Ticks can end the fault."""
    shell, service, clock = _shell()
    shell.start()
    on = {key: handler for key, (handler, _) in service.subscriptions.items()}
    on[service.keys.arms_event](arm_event(1, shell.wall(), "fault", reason="left feedback"), "")
    assert (_arms(service)[-1].kind, _arms(service)[-1].params) == (
        "release",
        {"reason": "arm_fault"},
    )
    [fault] = [s for s in _states(service) if s.state == "fault"]
    _run(shell, clock, 1.0)
    assert [c for c in _arms(service) if "retry" in c.params]
    assert "rest" not in [c.kind for c in _arms(service)]
    on[service.keys.arms_event](arm_event(2, shell.clock.now(clock.mono), "at_rest"), "")
    _run(shell, clock, 1.2)
    idle = _states(service)[-1]
    assert (idle.state, idle.reason) == ("idle", "fault_cleared")
    assert idle.t - fault.t >= 1.0  # fault_hold_s
    assert _arms(service)[-1].kind == "rest"


def test_a_silent_status_releases_the_hug_after_status_stale_s() -> None:
    """The sensor's worker freezes mid-hug: only its 1 Hz status stops; 2.5 s later the
    arms open."""
    shell, service, clock = _shell()
    t = _into_a_hug(shell, service)
    status, _ = service.subscriptions[service.keys.status()]
    status(service_status(1, t, "sensor"), "huggie/status/sensor")
    estimate, _ = service.subscriptions[service.keys.perception_gesture]
    for i in range(20):  # perception goes on: only the sensor's status is missing
        _run(shell, clock, 0.2)
        now = shell.clock.now(clock.mono)
        estimate(gesture_estimate(10 + i, now, "hold"), "")
        status(service_status(2 + i, now, "arms"), "huggie/status/arms")
        if _arms(service)[-1].kind == "release":
            break
    release = _arms(service)[-1]
    assert (release.kind, release.params) == ("release", {"reason": "stale:sensor"})
    assert 2.5 <= release.t - t <= 2.5 + 0.25


def test_closing_that_never_finishes_releases_after_closing_timeout_s() -> None:
    shell, service, clock = _shell(closing_timeout_s=1.5)
    shell.start()
    t = shell.wall()
    user, _ = service.subscriptions[service.keys.vision_user]
    for seq, (dt, present) in enumerate(((0.1, False), (0.2, True), (0.3, True)), start=1):
        user(user_observation(seq, t + dt, present, distance_m=2.5), "")
    user(user_observation(4, t + 0.4, True, approaching=True, distance_m=1.0), "")
    assert _arms(service)[-1].kind == "embrace"
    embraced = _arms(service)[-1].t
    _run(shell, clock, 2.0)
    release = next(c for c in _arms(service) if c.kind == "release")
    assert release.params == {"reason": "closing_timeout"}
    assert 1.5 <= release.t - embraced <= 1.6
