"""The real vision service's failing thread ends it with EXIT_FAILED, for its supervisor.

The fault suite (test_fail_open.py) runs the whole robot without a camera, so its ``vision`` is
vision's stand-in; this is the case it would otherwise prove on ``huggiebot vision`` itself:
SIGUSR2 arms the failpoint its processing thread passes on every loop, the thread raises, and
the process exits with 70 (EXIT_FAILED) within a moment, its last status saying ``failed``.
"""

from __future__ import annotations

import signal

import pytest

from common.keys import Keys
from common.messages import ServiceStatus
from common.runtime import EXIT_FAILED
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service


def test_a_failing_vision_thread_ends_the_service_with_exit_failed(
    procs: Procs, bus_port: int
) -> None:
    with Probe(bus_port, Keys("huggie").status("vision"), ServiceStatus) as status:
        vision = procs.huggiebot(
            "vision", "bus", name="vision", env={"HUGGIEBOT_FAULT_INJECTION": "1"}
        )
        wait_until(lambda: any(s.state == "running" for s in status.snapshot()), 30)
        vision.signal(signal.SIGUSR2)
        assert vision.wait(timeout=15) == EXIT_FAILED, vision.stderr()[-2000:]
        assert "thread vision failed" in vision.stderr(), vision.stderr()[-2000:]
        wait_until(lambda: status.snapshot()[-1].state == "failed", 5)
