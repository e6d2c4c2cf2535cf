"""One perception process serves two robots at once, each under its own keys."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ChestSample, ContactEvent, GestureEstimate, Heartbeat
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_ready import wait_matched
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
SAMPLES = 45 * 7
ROBOTS = ("left-lab", "right-lab")


def test_two_robots_one_process(procs: Procs, bus_port: int, gesture_model: Path) -> None:
    perception = procs.huggiebot(
        "perception", "--all-robots", "--model", str(gesture_model), name="p"
    )
    perception.wait_for_output("bus open", timeout=20)
    with (
        Probe(bus_port, Keys.fleet().perception_gesture, GestureEstimate) as gestures,
        Probe(bus_port, Keys.fleet().perception_contact, ContactEvent) as contacts,
        Probe(bus_port, Keys.fleet().heartbeat("perception"), Heartbeat) as beats,
    ):
        session = open_session(BusSettings(port=bus_port))
        pubs = {r: session.declare_publisher(Keys(r).chest_sample) for r in ROBOTS}
        for pub in pubs.values():
            wait_matched(pub)  # perception's subscription has reached this session
        rng = np.random.default_rng(0)
        rise = {"left-lab": 60.0, "right-lab": 0.0}  # only the left robot is being hugged
        t0 = time.time()
        for k in range(1, SAMPLES + 1):
            for r in ROBOTS:
                touch = rise[r] if k > 45 else 0.0
                msg = ChestSample(
                    seq=k,
                    t=t0 + k / 45,  # the board's 45 Hz, sent faster: windows are in time
                    pressure_pa=101_000.0 + touch + float(rng.normal(0, 2)),
                    mic=int(rng.integers(3, 30)),
                )
                pubs[r].put(msg.encode())
            time.sleep(1 / 180)  # the streams' pace, 4x real time: not a synchronisation

        def handled(robot: str) -> int:
            key = Keys(robot).heartbeat("perception")
            return max((b.handled for k, b in beats.keyed() if k == key), default=0)

        # Heartbeats come every 0.1 s of message time, about 18 samples here: once each
        # robot's count is that close to the end, the right robot's quiet stream has been
        # read and had its chance to say something.
        wait_until(lambda: all(handled(r) >= SAMPLES - 20 for r in ROBOTS), timeout=10)
        wait_until(gestures.snapshot, timeout=10)
        for pub in pubs.values():
            pub.undeclare()
        session.close()
    contact_keys = {key for key, _ in contacts.keyed()}
    gesture_keys = {key for key, _ in gestures.keyed()}
    assert contact_keys == {Keys("left-lab").perception_contact}
    assert gesture_keys == {Keys("left-lab").perception_gesture}
    assert perception.stderr().count("following the chest stream of robot") == 2
