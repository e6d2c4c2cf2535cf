"""The simulated arm driver (`huggiebot arms-sim`) alone on a real bus: it runs only commands
that are fresh by their own stamp."""

from __future__ import annotations

import time

import numpy as np
import pytest

from common.keys import Keys
from common.messages import JointCommand, JointFeedback, ServiceStatus
from sim.arms.failsafe import HOLD_AFTER_S
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
PUSH = np.array([20.0, 0.0, 0.0, 0.0, 0.0, 0.0])
"""Lift the left arm at 20°/s: a motion the feedback shows within a few ticks."""


def lift(feedback: Probe[JointFeedback], since: int) -> float:
    """How far the left arm's lift moved over the readings after the first ``since``."""
    left = [m.angles_deg[0] for m in feedback.snapshot()[since:] if m.arm == "left"]
    return float(max(left) - min(left)) if len(left) > 1 else 0.0


def test_commands_older_than_the_hold_bound_are_dropped_counted_and_logged(
    procs: Procs, bus_port: int
) -> None:
    with (
        Probe(bus_port, KEYS.driver_feedback("left"), JointFeedback) as feedback,
        Probe(bus_port, KEYS.status("arms-sim"), ServiceStatus) as status,
        Sender(bus_port) as controller,
    ):
        sim = procs.huggiebot("arms-sim", name="arms-sim")
        sim.wait_for_output("simulated JACO arms ready", timeout=20)
        wait_until(lambda: len(feedback.snapshot()) > 10, 10)

        def send(stamp_age_s: float, seconds: float) -> None:
            """Commands at 100 Hz for ``seconds``, each stamped ``stamp_age_s`` in the past."""
            end = time.monotonic() + seconds
            seq = 0
            while time.monotonic() < end:
                seq += 1
                controller.put(
                    KEYS.driver_command("left"),
                    JointCommand(
                        seq=seq, t=time.time() - stamp_age_s, arm="left", velocities_dps=PUSH
                    ),
                )
                time.sleep(0.01)

        before = len(feedback.snapshot())
        send(stamp_age_s=HOLD_AFTER_S + 0.1, seconds=1.0)  # queued while frozen: all stale
        assert lift(feedback, before) < 0.05
        stale = wait_until(
            lambda: [m for m in status.snapshot() if int(m.detail.get("stale_commands") or 0)],
            5,
        )
        assert int(stale[-1].detail["stale_commands"] or 0) >= 50
        sim.wait_for_output("dropped a left arm command stamped", timeout=5)

        before = len(feedback.snapshot())
        send(stamp_age_s=0.0, seconds=1.0)  # fresh: run
        assert lift(feedback, before) > 5.0
