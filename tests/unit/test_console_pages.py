"""The console's pure parts: requests in flight and their answers, the arms' emergency stop and
reset and theirs, chest batches."""

from __future__ import annotations

import pytest

from common import messages as msg
from common.fields import Scalar
from services.console.pages import ArmCommands, ChestBatch, Requests, gesture_page

pytestmark = pytest.mark.unit


def reply(seq: int, operator: str = "ana", accepted: bool = False) -> msg.WizardReply:
    return msg.WizardReply(
        seq=1, t=1.0, request_seq=seq, operator=operator, action="rub", accepted=accepted, reason=""
    )


def test_a_request_is_numbered_and_waits_for_its_own_answer() -> None:
    r = Requests("ana")
    first = r.make({"type": "request", "action": "rub"}, 100.0)
    second = r.make({"type": "request", "action": "release"}, 100.1)
    assert isinstance(first, msg.WizardRequest) and isinstance(second, msg.WizardRequest)
    assert (first.seq, second.seq, first.operator, second.action) == (1, 2, "ana", "release")
    assert not r.answered(reply(1, operator="bob"))  # another operator's number 1
    assert not r.answered(reply(9))
    assert r.answered(reply(1)) and not r.answered(reply(1))  # answered once
    assert r.overdue(101.0) == []
    [late] = r.overdue(102.2)
    assert (late["seq"], late["action"], late["accepted"]) == (2, "release", False)
    assert "no answer from behavior within 2 s" in late["reason"]
    assert r.overdue(200.0) == []  # reported once


def test_a_bad_page_message_is_refused_with_the_reason() -> None:
    r = Requests("ana")
    assert "unknown action 'dance'" in str(r.make({"type": "request", "action": "dance"}, 1.0))
    assert "unknown message type 'hack'" in str(r.make({"type": "hack"}, 1.0))
    assert r.seq == 0 and not r.pending


def test_chest_samples_go_out_in_batches_and_nothing_twice() -> None:
    batch = ChestBatch()
    assert batch.flush() is None
    for i in range(3):
        batch.add(msg.ChestSample(seq=i, t=10.0 + i, pressure_pa=101_000.04 + i, mic=i))
    out = batch.flush()
    assert out == {
        "type": "chest",
        "t": [10.0, 11.0, 12.0],
        "pressure_pa": [101_000.0, 101_001.0, 101_002.0],
        "mic": [0, 1, 2],
    }
    assert batch.flush() is None


def test_probabilities_are_named() -> None:
    m = msg.GestureEstimate(
        seq=1,
        t=1.0,
        window_end_seq=5,
        label="pat",
        probabilities=(0.1, 0.2, 0.6, 0.1),
        latency_ms=0.3,
        gap=False,
    )
    assert gesture_page(m)["probabilities"] == {"hold": 0.1, "rub": 0.2, "pat": 0.6, "squeeze": 0.1}


def arm_event(cmd_id: str, kind: str, **detail: Scalar) -> msg.ArmEvent:
    return msg.ArmEvent(seq=1, t=1.0, command_id=cmd_id, kind=kind, detail=detail)


def test_an_emergency_stop_and_a_reset_go_to_the_arms_numbered_as_an_operators() -> None:
    arms = ArmCommands()
    now = 1_700_000_000.25
    stop = arms.make({"type": "arms", "command": "estop"}, now)
    again = arms.make({"type": "arms", "command": "reset"}, now)  # the same microsecond
    assert isinstance(stop, msg.ArmCommand) and isinstance(again, msg.ArmCommand)
    assert (stop.kind, stop.sender, stop.params, stop.t) == ("estop", "console", {}, now)
    assert stop.seq == int(now * 1_000_000) and again.seq == stop.seq + 1  # always growing
    assert again.kind == "reset" and stop.id != again.id
    assert stop.id.startswith("console-estop-") and len(stop.id) <= 64
    later = ArmCommands().make({"type": "arms", "command": "estop"}, now + 60)  # a restart
    assert isinstance(later, msg.ArmCommand) and later.seq > again.seq


def test_the_arms_answer_is_shown_for_its_own_command_until_the_final_one() -> None:
    arms = ArmCommands()
    stop = arms.make({"type": "arms", "command": "estop"}, 10.0)
    assert isinstance(stop, msg.ArmCommand)
    assert arms.answer(arm_event("behavior-7", "stopped")) is None  # not ours
    accepted = arms.answer(arm_event(stop.id, "accepted", command="estop"))
    assert accepted is not None and not accepted["final"] and accepted["event"] == "accepted"
    stopped = arms.answer(arm_event(stop.id, "stopped", by="console", was="embraced"))
    assert stopped is not None and stopped["final"]
    assert (stopped["type"], stopped["id"], stopped["command"]) == ("arms", stop.id, "estop")
    assert stopped["seq"] == stop.seq  # the page shows the newest command's news
    assert "the arms stopped" in stopped["text"] and "embraced" in stopped["text"]
    assert arms.answer(arm_event(stop.id, "stopped")) is None  # answered once

    reset = arms.make({"type": "arms", "command": "reset"}, 11.0)
    assert isinstance(reset, msg.ArmCommand)
    done = arms.answer(arm_event(reset.id, "reset", by="console", phase="stopped", latched=True))
    assert done is not None and done["final"] and done["event"] == "reset"
    assert "the emergency stop is over" in done["text"]

    refused = arms.make({"type": "arms", "command": "reset"}, 12.0)
    assert isinstance(refused, msg.ArmCommand)
    no = arms.answer(arm_event(refused.id, "refused", reason="'console' may not reset"))
    assert no is not None and no["final"] and no["event"] == "refused"
    assert no["text"] == "reset refused by the arms: 'console' may not reset"
    assert not arms.flights


def test_an_unanswered_arms_command_is_reported_once_and_a_late_answer_still_shown() -> None:
    arms = ArmCommands()
    stop = arms.make({"type": "arms", "command": "estop"}, 10.0)
    assert isinstance(stop, msg.ArmCommand)
    assert arms.overdue(11.9) == []
    [late] = arms.overdue(12.0)
    assert (late["id"], late["event"], late["final"], late["seq"]) == (
        stop.id,
        "unanswered",
        False,
        stop.seq,
    )
    assert "no answer from the arms within 2 s" in late["text"]
    assert arms.overdue(30.0) == []
    answer = arms.answer(arm_event(stop.id, "stopped", by="console", was="rest"))
    assert answer is not None and answer["final"]


def test_a_bad_arms_message_is_refused_and_sends_nothing() -> None:
    arms = ArmCommands()
    assert "unknown arms command 'invite'" in str(
        arms.make({"type": "arms", "command": "invite"}, 1)
    )
    assert "unknown arms command None" in str(arms.make({"type": "arms"}, 1.0))
    assert "unknown message type 'request'" in str(arms.make({"type": "request"}, 1.0))
    assert arms.seq == 0 and not arms.flights
