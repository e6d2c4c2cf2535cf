"""``huggiebot operator``: what it sends, and what it says when nobody answers."""

from __future__ import annotations

import subprocess
import threading

import pytest

from common.keys import Keys
from common.messages import ArmCommand, ArmEvent
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender
from tests.helpers.procs import HUGGIEBOT, loopback_env, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")


def operator(port: int, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*HUGGIEBOT, "operator", *args],
        env=loopback_env(port),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_a_reset_goes_on_arms_operator_as_the_operator_and_waits_for_the_answer(
    bus_port: int,
) -> None:
    with Probe(bus_port, KEYS.arms_operator, ArmCommand) as sent, Sender(bus_port) as arms:

        def answer() -> None:
            got = wait_until(sent.snapshot, 30)
            cmd = got[0]
            arms.put(
                KEYS.arms_event,
                ArmEvent(seq=1, t=cmd.t, command_id=cmd.id, kind="reset", detail={"by": "x"}),
            )

        answering = threading.Thread(target=answer, daemon=True)
        answering.start()
        done = operator(bus_port, "reset", "--timeout", "20")
        answering.join(timeout=5)
    assert done.returncode == 0, done.stderr
    [cmd] = sent.snapshot()
    assert (cmd.kind, cmd.sender) == ("reset", "operator")
    assert "arm_event" in done.stdout and "reset" in done.stdout


def test_no_answer_or_a_bad_timeout_is_said_plainly(bus_port: int) -> None:
    silent = operator(bus_port, "estop", "--timeout", "0.5")
    assert silent.returncode == 1
    assert "no answer from the arms within 0.5 s" in silent.stderr
    bad = operator(bus_port, "reset", "--timeout", "0")
    assert bad.returncode == 2 and "--timeout 0" in bad.stderr
