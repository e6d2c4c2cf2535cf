"""The behavior shell's pure half: messages ↔ events, the clock, readiness, settings, speech."""

from __future__ import annotations

import json
import logging
import math
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest

from common import messages as msg
from common.cli import main
from common.config import ConfigError, Source, load
from services.behavior import core, eq3, mapping
from services.behavior.shell import (
    BehaviorServiceSettings,
    build_model,
    core_settings,
    prepare,
)
from services.behavior.speech import Speaker, SpeechError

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


def _user(present: bool, **kw: object) -> msg.UserObservation:
    fields: dict[str, object] = dict(
        seq=1,
        t=3.0,
        present=present,
        track_id=4 if present else -1,
        distance_m=1.2 if present else None,
        height_m=1.71 if present else None,
        speed_mps=0.3,
        approaching=True,
        in_personal_space=True,
        bbox=(10, 20, 100, 400),
    )
    fields.update(kw)
    return msg.UserObservation(**fields)  # type: ignore[arg-type]


def test_user_observation_maps_to_user_seen_or_gone() -> None:
    assert mapping.user_event(_user(True)) == core.UserSeen(
        3.0, True, distance_m=1.2, height_m=1.71, approaching=True, in_personal_space=True
    )
    assert mapping.user_event(_user(False, approaching=False)) == core.UserGone(3.0)


@pytest.mark.parametrize("kind", msg.ARM_EVENT_KINDS)
def test_every_arm_event_kind_reaches_the_core(kind: str) -> None:
    m = msg.ArmEvent(seq=1, t=2.0, command_id="abc-b3", kind=kind, detail={"reason": "torque"})
    assert mapping.arm_event(m) == core.ArmEvent(2.0, kind, {"reason": "torque"})  # type: ignore[arg-type]


def test_arm_event_kinds_of_message_and_core_agree() -> None:
    assert set(msg.ARM_EVENT_KINDS) == set(core.ArmEventKind.__args__)  # type: ignore[attr-defined]


@pytest.mark.parametrize("action", msg.WIZARD_ACTIONS)
def test_wizard_requests_map_to_triggers(action: str) -> None:
    m = msg.WizardRequest(seq=1, t=4.0, action=action, operator="ana")
    assert mapping.wizard_event(m) == core.WizardTrigger(4.0, action, "ana")  # type: ignore[arg-type]
    assert set(msg.WIZARD_ACTIONS) == set(core.WIZARD_ACTIONS)


def _status(connected: bool = True, rate_low: bool = False) -> msg.SensorStatus:
    return msg.SensorStatus(
        seq=1,
        t=1.0,
        port="/dev/ttyACM0",
        connected=connected,
        rate_hz=22.5 if rate_low else 45.0,
        rate_low=rate_low,
        samples=100,
        parse_errors={},
    )


def test_chest_problems_are_named() -> None:
    assert mapping.chest_problem(_status()) is None
    assert "disconnected" in str(mapping.chest_problem(_status(connected=False)))
    assert "22.5 Hz" in str(mapping.chest_problem(_status(rate_low=True)))


# --------------------------------------------------------------------------- commands → messages


def test_arm_commands_get_a_unique_id_per_run_and_sequence() -> None:
    c = core.ArmCommand(8.0, "embrace", {"height_m": 1.7})
    a = mapping.arm_command_message(c, 1, "f00d01")
    b = mapping.arm_command_message(c, 2, "f00d01")
    other_run = mapping.arm_command_message(c, 1, "beef02")
    assert len({a.id, b.id, other_run.id}) == 3
    assert (a.seq, a.t, a.kind, a.params) == (1, 8.0, "embrace", {"height_m": 1.7})
    assert msg.ArmCommand.decode(a.encode()) == a


def test_release_reason_travels_in_the_params() -> None:
    m = mapping.arm_command_message(core.ArmCommand(1.0, "release", {"reason": "torque"}), 5, "r")
    assert m.params == {"reason": "torque"} and m.kind == "release"


def test_speech_and_state_messages() -> None:
    speech = mapping.speech_message(core.Say(1.0, core.INVITE_TEXT), 3)
    assert speech == msg.Speech(seq=3, t=1.0, text="Can I have a hug, please?")
    state = mapping.state_message(core.StateChanged(2.0, core.Phase.HUGGING, "baseline_taken"), 4)
    assert state == msg.BehaviorState(seq=4, t=2.0, state="hugging", reason="baseline_taken")
    assert msg.BehaviorState.decode(state.encode()) == state


def _decision_from_a_hug(label: eq3.Gesture) -> core.Decision:
    b = core.Behavior(PAPER, core.BehaviorSettings(stale_after_s=None), seed=4)
    events: list[core.Event] = [
        core.ServicesReady(0.0),
        core.UserSeen(0.9, True, 1.0, 1.7, False, True),  # invited
        core.UserSeen(1.0, True, 1.0, 1.7, False, True),  # standing, thinking it over
        core.UserSeen(1.1, True, 1.0, 1.7, True, True),  # starts walking in: consent
        core.ArmEvent(3.0, "closed"),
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
    clock = mapping.MessageClock(start_t=0.0, start_mono=0.0)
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


def test_nothing_needed_is_ready_at_once_and_only_once() -> None:
    r = mapping.Readiness.of(())
    assert r.check() and not r.check()


# ----------------------------------------------------------------------------------- settings


def _settings(env: dict[str, str] | None = None, **over: str) -> BehaviorServiceSettings:
    source = Source(env=env or {}, overrides={"behavior": over}, overrides_are_text=True)
    return load(BehaviorServiceSettings, "behavior", source)


def test_defaults_are_the_cores_defaults_with_the_papers_model() -> None:
    s = _settings()
    assert core_settings(s) == core.BehaviorSettings()
    assert build_model(s) == PAPER
    assert s.needed == ("perception", "vision", "arms")
    assert s.speak == "auto" and not s.wizard and s.tick_hz >= 10


def test_paper_mode_is_huggiebot_3_exactly_unless_overridden() -> None:
    assert core_settings(_settings(paper_mode="true")) == core.BehaviorSettings.paper()
    guarded = core_settings(_settings(paper_mode="true", regrip_guard_s="0.3"))
    assert guarded == replace(core.BehaviorSettings.paper(), regrip_guard_s=0.3)


def test_zero_turns_a_safeguard_off() -> None:
    c = core_settings(
        _settings(
            regrip_guard_s="0", invite_timeout_s="0", stale_after_s="0", contact_timeout_s="0"
        )
    )
    assert (c.regrip_guard_s, c.invite_timeout_s, c.stale_after_s, c.contact_timeout_s) == (
        0.0,
        None,
        None,
        None,
    )
    c = core_settings(_settings(invite_timeout_s="12", stale_after_s="2.5"))
    assert (c.invite_timeout_s, c.stale_after_s) == (12.0, 2.5)


def test_settings_come_from_the_environment() -> None:
    s = _settings(
        {
            "HUGGIEBOT_BEHAVIOR_WIZARD": "yes",
            "HUGGIEBOT_BEHAVIOR_NEEDED": "perception,arms,wizard",
            "HUGGIEBOT_BEHAVIOR_SEED": "42",
            "HUGGIEBOT_BEHAVIOR_M": "inf",
        }
    )
    assert s.wizard and core_settings(s).wizard
    assert s.needed == ("perception", "arms", "wizard") and s.seed == 42
    assert math.isinf(build_model(s).m)
    assert prepare(s).seed == 42 and prepare(_settings()).seed >= 0


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"tick_hz": "2"}, "--tick-hz"),
        ({"speak": "loud"}, "auto, espeak, log"),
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


# ------------------------------------------------------------------------------------- speech


class FakeProc:
    def __init__(self) -> None:
        self.done = False

    def poll(self) -> int | None:
        return 0 if self.done else None


def test_without_espeak_the_text_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    speaker = Speaker("auto", which=lambda _: None)
    with caplog.at_level(logging.INFO):
        speaker.say("Can I have a hug, please?")
    assert "speech (no espeak-ng installed): Can I have a hug, please?" in caplog.text
    assert not speaker.aloud


def test_log_mode_never_looks_for_espeak(caplog: pytest.LogCaptureFixture) -> None:
    speaker = Speaker("log", which=lambda _: "/usr/bin/espeak-ng")
    with caplog.at_level(logging.INFO):
        speaker.say("hello")
    assert "speech (speak=log): hello" in caplog.text


def test_espeak_is_started_and_never_waited_for() -> None:
    started: list[list[str]] = []
    procs: list[FakeProc] = []

    def spawn(argv: list[str]) -> subprocess.Popen[bytes]:
        started.append(argv)
        procs.append(FakeProc())
        return procs[-1]  # type: ignore[return-value]

    speaker = Speaker("auto", which=lambda _: "/usr/bin/espeak-ng", spawn=spawn)
    speaker.say("Can I have a hug, please?")
    speaker.say("again")
    assert started == [
        ["/usr/bin/espeak-ng", "--", "Can I have a hug, please?"],
        ["/usr/bin/espeak-ng", "--", "again"],
    ]
    procs[0].done = True
    speaker.say("third")  # the finished one is reaped, the running ones kept
    assert len(speaker._running) == 2


def test_espeak_demanded_but_missing_fails_at_start() -> None:
    with pytest.raises(SpeechError, match="espeak-ng is not on PATH"):
        Speaker("espeak", which=lambda _: None)


def test_a_failing_espeak_falls_back_to_the_log(caplog: pytest.LogCaptureFixture) -> None:
    def spawn(argv: list[str]) -> subprocess.Popen[bytes]:
        raise OSError("exec format error")

    speaker = Speaker("auto", which=lambda _: "/bin/espeak-ng", spawn=spawn)
    with caplog.at_level(logging.INFO):
        speaker.say("hi")
    assert "espeak-ng failed" in caplog.text and "hi" in caplog.text
