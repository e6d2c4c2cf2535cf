"""The console's pure parts: requests in flight and their answers, chest batches."""

from __future__ import annotations

import pytest

from common import messages as msg
from services.console.pages import ChestBatch, Requests, gesture_page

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
