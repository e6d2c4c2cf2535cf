"""The simulation's narration, fed by hand: the lines it tells and the summary it makes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from common.fields import Scalar
from common.messages import (
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    GestureEstimate,
    ServiceStatus,
    SimTruth,
    WizardReply,
)
from sim.narration import ChildExit, Narrator, VisitorLeft, summary_lines

pytestmark = pytest.mark.unit

T0 = 1_000_000.0


def visitor(t: float, number: int, stage: str, hugs: int, wish: float | None = None) -> SimTruth:
    fields: dict[str, Scalar] = {
        "visitor": number,
        "stage": stage,
        "hugs": hugs,
        "leans_back": False,
        "wish_t": None if wish is None else T0 + wish,
    }
    return SimTruth(seq=1, t=T0 + t, label="visitor", fields=fields)


def touch(t: float, action: str, hug: int = 1) -> SimTruth:
    fields: dict[str, Scalar] = {
        "action": action,
        "contact": action not in ("idle", "regrip"),
        "visitor": 1,
        "hug": hug,
        "since": T0 + t,
    }
    return SimTruth(seq=1, t=T0 + t, label="touch", fields=fields)


def arms_touch(t: float, touches: int) -> SimTruth:
    return SimTruth(seq=1, t=T0 + t, label="arms", fields={"touches": touches})


def felt(t: float, label: str) -> GestureEstimate:
    return GestureEstimate(
        seq=1,
        t=T0 + t,
        window_end_seq=1,
        label=label,
        probabilities=(0.25, 0.25, 0.25, 0.25),
        latency_ms=3.0,
        gap=False,
    )


def event(t: float, kind: str, **detail: Scalar) -> ArmEvent:
    return ArmEvent(seq=1, t=T0 + t, command_id="c", kind=kind, detail=detail)


def decision(t: float, trigger: str, chosen: str, mode: str = "layered") -> BehaviorDecision:
    return BehaviorDecision(
        seq=1,
        t=T0 + t,
        index=0,
        trigger=trigger,
        mode=mode,
        probabilities=(0.01, 0.30, 0.14, 0.55),
        draw=0.9,
        chosen=chosen,
        excluded=(),
    )


def status(
    t: float, service: str, dropped: int, state: str = "running", **detail: Scalar
) -> ServiceStatus:
    return ServiceStatus(
        seq=1,
        t=T0 + t,
        service=service,
        state=state,
        uptime_s=t,
        received=0,
        published=0,
        dropped_invalid=dropped,
        dropped_overflow=0,
        handler_errors=0,
        detail=detail,
    )


def hug_with_a_rub() -> tuple[Narrator, list[str]]:
    """Visitor 1: held at 10 s, a baseline hold, a rub 14-17 s, hold again, hands off at 20 s;
    the behavior releases on contact off and no arm touches them from 21 s."""
    n = Narrator(start_t=T0)
    events: list[Any] = [
        visitor(2.0, 1, "arriving", 0),
        event(10.0, "closed"),
        visitor(10.1, 1, "hugging", 1),
        touch(10.0, "hold"),
        touch(14.0, "rub"),
        touch(17.0, "hold"),
    ]
    windows = [10.5 + 0.2 * k for k in range(48)]  # up to 19.9 s
    labels = {round(t, 1): "rub" if 14.6 <= t <= 17.4 else "hold" for t in windows}
    labels[19.1] = "pat"  # a false alarm during the true hold, well after it began
    for t in windows:
        events.append(felt(t, labels[round(t, 1)]))
        if round(t, 1) == 15.1:
            events += [
                decision(15.0, "rub", "squeeze"),
                event(15.1, "gesture_started", gesture="squeeze"),
            ]
    events += [
        event(17.1, "gesture_finished", gesture="squeeze", duration_s=2.0, interrupted=False),
        touch(20.0, "idle"),
        visitor(20.0, 1, "hugging", 1, wish=20.0),
        BehaviorState(seq=1, t=T0 + 20.6, state="releasing", reason="contact_off"),
        event(20.65, "released", reason="command", asked="contact_off"),
        arms_touch(20.7, 2),
        arms_touch(21.0, 0),
        arms_touch(21.1, 0),
        arms_touch(21.35, 0),
        arms_touch(21.4, 0),
        visitor(21.5, 1, "leaving", 1),
        VisitorLeft(T0 + 21.45, "the arms opened (released: command)"),
    ]
    lines = [line for e in sorted(events, key=lambda e: e.t) for line in n.hear(e)]
    return n, lines


def test_each_event_that_matters_is_one_line_truth_next_to_felt() -> None:
    _, lines = hug_with_a_rub()
    text = "\n".join(lines)
    assert lines[0] == "    2.0 s  visitor 1 walks in"
    assert "   10.0 s  hug 1: the arms closed around visitor 1" in lines
    assert "   14.0 s  hug 1: truth rub" in lines
    assert "   14.7 s  hug 1: felt rub (truth rub)" in lines  # the label's change, not each window
    assert sum("felt hold" in line for line in lines) == 3  # at the start, after rub, after pat
    assert "   19.1 s  hug 1: felt pat (truth hold)" in lines
    assert "hug 1: robot answers rub with squeeze (layered, p 0.55)" in text
    assert "hug 1: arms squeeze started" in text and "arms squeeze finished after 2.0 s" in text
    assert "   20.0 s  hug 1: truth hands off" in lines
    release = [line for line in lines if "released:" in line and "leaves" not in line]
    assert release == [
        "   21.0 s  hug 1: released: contact_off (behavior); free 1.0 s after the visitor's wish"
    ]
    assert lines[-1] == "   21.4 s  visitor 1 leaves: the arms opened (released: command)"


def test_the_summary_scores_each_true_gesture_leniently_and_strictly() -> None:
    n, _ = hug_with_a_rub()
    s = n.summary()
    rub, pat, hold = s["detection"]["rub"], s["detection"]["pat"], s["detection"]["hold"]
    assert (rub["bouts"], rub["felt"], rub["lenient"], rub["strict"]) == (1, 1, 1.0, 1.0)
    assert rub["windows"] == 10 and rub["windows_right"] == 10  # 15.1-16.9 s, wholly in the rub
    assert (pat["bouts"], pat["said_during_hold"], pat["strict"]) == (0, 1, 0.0)
    assert hold["bouts"] == 2 and hold["felt"] == 2
    assert hold["windows_right"] == hold["windows"] - 1  # the false pat
    assert s["responses"]["chosen"] == {"squeeze": 1}
    assert s["responses"]["by_detected"] == {"rub": {"squeeze": 1}}
    assert s["releases"] == {
        "contact_off": {"count": 1, "median_s": 1.0, "max_s": 1.0, "not_free": 0}
    }
    assert (s["visitors"], s["hugs"], s["arms_closed"]) == (1, 1, 1)
    json.dumps(s)  # it is written as summary.json
    text = "\n".join(summary_lines({**s, "run_folder": "/runs/x"}))
    assert "hold 2/2 felt" in text and "rub 1/1 felt, strict 1/1 (windows 10/10)" in text
    assert "during true holds, windows that named a gesture: pat 1" in text
    assert "contact_off 1 (wish to free median 1.0 s, max 1.0 s)" in text
    assert "run folder: /runs/x" in text


def test_a_lean_back_is_the_arms_own_release_and_a_bounce_is_not_free() -> None:
    n = Narrator(start_t=T0)
    for e in (
        visitor(1.0, 1, "arriving", 0),
        event(5.0, "closed"),
        visitor(9.0, 1, "hugging", 1, wish=9.0),
        event(9.5, "released", reason="torque", force_n=80.0),
        arms_touch(9.6, 0),
        arms_touch(9.7, 1),  # a bounce: still touched
        arms_touch(9.8, 0),
    ):
        assert not any("released" in line for line in n.hear(e))
    assert n.hear(arms_touch(10.2, 0)) == [
        "    9.8 s  hug 1: released: torque (the user leaned back); free 0.8 s after the "
        "visitor's wish"
    ]
    assert n.summary()["release_list"][0]["by"] == "arms"


def test_a_release_with_nobody_held_is_no_hug_release_and_one_never_free_is_said() -> None:
    n = Narrator(start_t=T0)
    n.hear(event(1.0, "released", reason="recovered", after="left_lift"))  # nobody held
    assert n.summary()["releases"] == {}
    n.hear(event(2.0, "closed"))
    n.hear(event(3.0, "released", reason="watchdog", behavior="silent"))
    n.hear(arms_touch(3.1, 3))
    s = n.summary()
    assert s["releases"] == {
        "watchdog": {"count": 1, "median_s": None, "max_s": None, "not_free": 1}
    }
    assert "1 not free at the end" in "\n".join(summary_lines(s))


def test_faults_say_their_cause_and_drops_are_told_when_they_rise() -> None:
    n = Narrator(start_t=T0)
    fault = n.hear(event(4.0, "fault", reason="left_lift is 12.5° from where it is driven"))
    assert fault == ["    4.0 s  FAULT arms: left_lift is 12.5° from where it is driven"]
    assert n.hear(BehaviorState(seq=1, t=T0 + 4.1, state="fault", reason="arm_fault")) == [
        "    4.1 s  FAULT behavior: arm_fault (it releases and waits)"
    ]
    assert n.hear(BehaviorState(seq=1, t=T0 + 6, state="idle", reason="fault_cleared")) == [
        "    6.0 s  behavior out of fault: fault_cleared"
    ]
    gone = ChildExit(T0 + 7.0, "perception", 1, "/runs/x/perception.log", restarting=True)
    assert n.hear(gone) == [
        "    7.0 s  perception exited with code 1; restarting (log: /runs/x/perception.log)"
    ]
    killed = n.hear(ChildExit(T0 + 8.0, "record", -9, "/runs/x/record.log", restarting=False))
    assert "record was killed by signal 9; it stays down" in killed[0]
    assert n.hear(status(1.0, "perception", 0)) == []
    assert n.hear(status(2.0, "perception", 3)) == [
        "    2.0 s  perception dropped 3 invalid message(s) (3 in all)"
    ]
    assert n.hear(status(3.0, "perception", 3)) == []
    assert n.hear(status(9.0, "perception", 2))[0].endswith(
        "dropped 2 invalid message(s) (5 in all)"
    )
    failed = n.hear(status(9.5, "vision", 0, state="failed"))
    assert failed and "FAULT vision failed" in failed[0]
    assert n.hear(status(10.0, "vision", 0, state="failed")) == []  # said once
    s = n.summary()
    assert s["dropped_invalid"] == {"perception": 5}
    assert s["faults"]["arms: left_lift is 12.5° from where it is driven"] == 1
    assert s["faults"]["perception: exited with code 1"] == 1
    assert s["faults"]["behavior: arm_fault"] == 1
    n.hear(event(11.0, "fault", reason="left_lift is 9.1° from where it is driven"))
    assert n.summary()["faults"]["arms: left_lift is 12.5° from where it is driven"] == 2


def test_the_operators_choice_is_told_as_such() -> None:
    n = Narrator(start_t=T0)
    assert n.hear(decision(3.0, "hold", "pat", mode="wizard")) == [
        "    3.0 s  the operator chose pat"
    ]
    assert n.summary()["responses"]["modes"] == {"wizard": 1}
    reply = WizardReply(
        seq=1,
        t=T0 + 4.0,
        request_seq=1,
        operator="ana",
        action="rub",
        accepted=False,
        reason="not in a hug (state idle)",
    )
    assert n.hear(reply) == [
        "    4.0 s  operator ana asked rub: refused: not in a hug (state idle)"
    ]


def test_the_same_touch_state_again_is_not_a_new_line() -> None:
    n = Narrator(start_t=T0)
    assert n.hear(touch(0.0, "idle", hug=0)) == []  # nobody there yet
    assert n.hear(touch(1.0, "hold")) == ["    1.0 s  hug 1: truth hold"]
    again = SimTruth(seq=2, t=T0 + 2.0, label="touch", fields=dict(touch(1.0, "hold").fields))
    assert n.hear(again) == []
    assert n.hear(touch(3.0, "regrip")) == [
        "    3.0 s  hug 1: truth re-grip (hands off the back a moment)"
    ]


def test_the_launcher_reads_departures_from_the_storys_log() -> None:
    from sim.launch import departures

    notes = [
        "    4.1 s  waiting for an invitation: stopped",
        "   51.8 s  leaving: the arms never closed",
    ]
    assert departures(notes) == [(51.8, "the arms never closed")]


def test_a_fault_only_a_status_names_is_told_once_it_lasts() -> None:
    n = Narrator(start_t=T0)
    waiting = "waiting for joint feedback from the arm driver"
    assert n.hear(status(1.0, "arms", 0, fault=waiting)) == []
    assert n.hear(status(3.0, "arms", 0)) == []  # over within seconds: normal at start-up
    assert n.hear(status(4.0, "arms", 0, fault=waiting)) == []
    assert n.hear(status(9.5, "arms", 0, fault=waiting)) == [
        f"    9.5 s  FAULT arms (its status, for 6 s): {waiting}"
    ]
    assert n.hear(status(12.0, "arms", 0, fault=waiting)) == []  # told once
    n.hear(event(20.0, "fault", reason="tracking lost"))
    assert n.hear(status(30.0, "arms", 0, fault="tracking lost")) == []  # the event said it
    assert n.summary()["faults"] == {f"arms: {waiting}": 1, "arms: tracking lost": 1}


def test_the_supervisor_tells_each_exit_once_with_its_code(tmp_path: Path) -> None:
    import os
    import sys
    import time

    from sim.supervisor import Child, Supervisor

    heard: list[tuple[str, int, bool]] = []
    quits = Child(
        "quits", [sys.executable, "-c", "raise SystemExit(3)"], dict(os.environ), tmp_path / "q.log"
    )
    once = Child(
        "once",
        [sys.executable, "-c", "raise SystemExit(4)"],
        dict(os.environ),
        tmp_path / "o.log",
        restart=False,
    )
    sup = Supervisor(
        [quits, once], on_exit=lambda c, code, again: heard.append((c.name, code, again))
    )
    sup.start_rest()
    try:
        for popen in (quits.popen, once.popen):
            assert popen is not None
            popen.wait(timeout=20)
        sup.watch(time.monotonic())
        sup.watch(time.monotonic())  # the same exits: not told again
        assert sorted(heard) == [("once", 4, False), ("quits", 3, True)]
    finally:
        sup.stop_all()


def test_the_back_off_doubles_on_quick_deaths_and_resets_after_a_healthy_run(
    tmp_path: Path,
) -> None:
    import os
    import sys
    import time

    from sim.supervisor import HEALTHY_S, MAX_BACKOFF_S, Child, Supervisor

    quits = Child(
        "quits", [sys.executable, "-c", "raise SystemExit(1)"], dict(os.environ), tmp_path / "q.log"
    )
    sup = Supervisor([quits])
    sup.start_rest()
    now = time.monotonic()
    waits = []
    try:
        for death in range(6):
            assert quits.popen is not None
            quits.popen.wait(timeout=20)
            if death == 4:  # this one ran for a healthy while before it died
                quits.started_at = now - HEALTHY_S
            sup.watch(now)
            waits.append(round(quits.next_start - now, 3))
            now = quits.next_start
            sup.watch(now)  # restarted
    finally:
        sup.stop_all()
    assert waits == [1.0, 2.0, 4.0, MAX_BACKOFF_S, 1.0, 2.0]
    assert quits.restarts == 6
